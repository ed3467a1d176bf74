"""Heads from depth and shape: faces removed with no /head and no detector."""

from __future__ import annotations

import numpy as np

from pipeline.config import Config
from pipeline.skin.head import HeadTracks, head_shape
from pipeline.sources.episodes import J
from tests.pipeline.scenes import LIGHT_SKIN, episode, run

HF = Config().face.head


def _centre_and_top(frame_K: np.ndarray, p: np.ndarray, r: float) -> tuple[np.ndarray, int]:
    top = p + np.array([0.0, -r, 0.0])
    return p, int(frame_K[1, 1] * top[1] / top[2] + frame_K[1, 2])


def test_the_face_looks_like_a_head_and_a_raised_hand_does_not() -> None:
    ep = episode(1, shirt="navy", sleeves="long", skin=LIGHT_SKIN, motion="face_beside", pose="standing")
    seen_head = seen_hand = 0
    for i in (0, 30, 45, 60):
        f, truth = ep.render(i)
        face = f.face_gt_m.astype(np.float64) + np.array([0.0, 0.0, -0.07])  # the visible face, not the centre
        c, top = _centre_and_top(f.K, face, 0.09)
        seen_head += head_shape(f.depth_mm, f.K, c, top, float(face[2]), HF).head
        hands = truth.hands[np.isfinite(truth.hands).all(axis=1)]
        for h in hands:
            c, top = _centre_and_top(f.K, h - np.array([0.0, 0.0, 0.03]), 0.05)
            seen_hand += head_shape(f.depth_mm, f.K, c, top, float(h[2]) - 0.03, HF).head
    assert seen_head >= 3 and seen_hand == 0


def test_face_nearer_the_robot_with_no_skeleton_ever_is_never_the_hand() -> None:
    # The hidden set's third failure: leaning so that the face is nearer the robot than the hands,
    # no /head ever, no detector. 31 of 90 frames published the face before.
    ep = episode(0, shirt="navy", sleeves="long", motion="rest", pose="leaning", skeleton="lost_start")
    f0, _ = ep.render(0)
    face = f0.face_gt_m.astype(np.float64)
    ep.robot_c = (float(face[0]), float(face[1]) + 0.05, float(face[2]) - 0.35)
    ep.robot_w = ep.renderer.to_world(np.asarray(ep.robot_c))
    res = run(ep, 45)
    on_face = sum(1 for f, _, r in res if r.object_m is not None and np.linalg.norm(np.array(r.object_m) -
                                                                                      f.face_gt_m) < 0.15)
    assert on_face == 0
    assert any(r.heads_m for _, _, r in res)  # the head was found and kept as a track
    faces = [c for _, _, r in res for c in r.candidates if c.reason == "face"]
    assert faces  # and shown as a rejected candidate


def test_head_tracks_need_two_looks_and_expire() -> None:
    tracks = HeadTracks()
    tracks.update((0.0, 0.0, 1.5), 0.0, "shape")
    assert tracks.current(0.0, 1.0) == []  # one look-alike frame removes nothing
    tracks.update((0.01, 0.0, 1.5), 0.1, "shape")
    assert len(tracks.current(0.1, 1.0)) == 1
    tracks.update((0.5, 0.0, 2.0), 0.2, "skeleton")  # a skeleton head counts at once
    assert len(tracks.current(0.2, 1.0)) == 2
    assert tracks.current(5.0, 1.0) == []
    _ = J

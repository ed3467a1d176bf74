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


def test_a_shape_head_never_moves_a_head_the_skeleton_placed() -> None:
    tracks = HeadTracks()
    tracks.update((0.0, -0.2, 0.6), 0.0, "skeleton")
    for k in range(3):  # a head-shaped patch of shirt 20 cm below the face, seen again and again
        tracks.update((0.0, 0.0, 0.65), 0.03 * (k + 1), "shape")
    placed = [t for t in tracks.tracks if t.source == "skeleton"]
    assert len(placed) == 1 and np.allclose(placed[0].position_m, (0.0, -0.2, 0.6))
    assert len(tracks.current(0.1, 1.0)) == 2  # both are removed, each where it was seen


def _face(centre: tuple[float, float, float], n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.asarray(centre) + rng.normal(0.0, 0.03, (n, 3))


def _frame(tracks: HeadTracks, t: float, pts: np.ndarray, looked: bool = True) -> None:
    tracks.observe(t, pts, 0.16, 30, lambda p, r: looked)
    tracks.end_frame(t)


def test_a_placed_head_is_kept_while_its_face_holds_still() -> None:
    tracks = HeadTracks()
    head = (0.0, -0.2, 0.6)
    tracks.update(head, 0.0, "skeleton")
    _frame(tracks, 0.0, _face(head))
    for k in range(1, 90):  # the skeleton is lost; the same face stays there for 3 s
        t = k / 30
        assert len(tracks.current(t, 1.0)) == 1, t
        _frame(tracks, t, _face(head, seed=k))
    # The face goes away (or changes: a hand comes to it): from then on it ages and expires.
    for k in range(90, 150):
        t = k / 30
        alive = len(tracks.current(t, 1.0))
        _frame(tracks, t, _face((0.12, -0.2, 0.6), seed=k))
        if t > 3.0 + 1.05:
            assert alive == 0, t


def test_a_placed_head_no_search_looks_at_does_not_age() -> None:
    tracks = HeadTracks()
    tracks.update((0.0, -0.2, 0.6), 0.0, "skeleton")
    _frame(tracks, 0.0, _face((0.0, -0.2, 0.6)))
    empty = np.zeros((0, 3))
    for k in range(1, 90):  # searches in the hand's region only, for 3 s: nothing is known of the head
        assert len(tracks.current(k / 30, 1.0)) == 1
        _frame(tracks, k / 30, empty, looked=False)
    for k in range(90, 150):  # looked at, and no face there: it ages from now on
        _frame(tracks, k / 30, empty)
    assert tracks.current(150 / 30, 1.0) == []


def test_a_shape_head_is_never_renewed_from_skin() -> None:
    tracks = HeadTracks()
    for k in range(2):
        tracks.update((0.0, -0.2, 0.6), k / 30, "shape")
    for k in range(2, 60):
        _frame(tracks, k / 30, _face((0.0, -0.2, 0.6), seed=k), looked=False)
    assert tracks.current(60 / 30, 1.0) == []


def test_the_face_stays_removed_after_the_skeleton_is_lost() -> None:
    # Random-suite episode 23 (suite seed 1): a person leaning in over the camera (the face 0.6 m
    # away, cut by the top and left of the frame), dim cool light, the skeleton lost at frame 38. A
    # head-shaped patch of the skin-coloured shirt used to drag the skeleton's head onto the chest,
    # and a second after the loss the face, which no head test can judge there, was followed.
    from pipeline.sources.episodes import Episode

    ep = Episode(1, 23)
    assert ep.skeleton_mode == "lost_mid"
    on_face = [float(np.linalg.norm(np.asarray(res.object_m) - f.face_gt_m)) < 0.12
               for f, _, res in run(ep, 90) if res.object_m is not None]
    assert on_face and not any(on_face)


def test_a_hand_beside_the_face_does_not_hide_the_head() -> None:
    # Suite seed 5, episode 9, frame 47: leaning, the hand (with a tan box) beside the face at its
    # depth, the skeleton lost from the start. The hand joins the silhouette in half of the face's
    # rows (24-28 cm wide there): measured by their median the face was too wide for its shoulders,
    # so no head was found and the face was followed as a hand. Touching things only widen rows: the
    # face's own width is its rows' lower quartile.
    from pipeline.sources.episodes import Episode

    f, _ = Episode(5, 9).render(47)
    # The face candidate as the skin node measured it: its skin centroid, top row and surface depth.
    shape = head_shape(f.depth_mm, f.K, np.array([-0.328, -0.155, 1.103]), 132, 1.100, HF)
    assert shape.head, shape
    assert HF.min_width_m <= shape.face_w_m <= 0.18

"""Each skin-branch mechanism on a scene where it matters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.messages import Frame
from pipeline.recording import Recording
from pipeline.skeleton import SkeletonNode
from pipeline.skin.facedetect import FaceDetectorNode
from pipeline.skin.node import SkinNode
from pipeline.sources.scenes import SyntheticScene
from pipeline.sources.synthetic import synth_recording


def _robot_at_face(cfg: Config, frame: Frame) -> Config:
    face = frame.face_gt_m
    return apply_patch(cfg, {"robot": {"position_m": [float(face[0]), float(face[1]), float(face[2]) - 0.3]}})


@pytest.mark.parametrize("with_skeleton", [True, False])
def test_face_nearer_the_robot_than_the_hand_is_never_chosen(with_skeleton: bool) -> None:
    scene = SyntheticScene("handover", "vga", 0)  # a light, near, frontal face: the detector sees it
    cfg = apply_patch(Config(), {"face": {"detector": {"enabled": True, "every_n_frames": 1}}})
    first = scene.render(0)
    cfg = _robot_at_face(cfg, first)
    skin, skel, det = SkinNode(), SkeletonNode(), FaceDetectorNode()
    det.open()
    for i in range(0, 60, 3):
        frame = scene.render(i)
        if not with_skeleton:
            frame = dataclasses.replace(frame, skeleton_m=None)
        joints = skel.process(cfg, frame)
        res = skin.process(cfg, frame, joints, det.process(cfg, frame, joints))
        if res.object_m is not None:
            assert np.linalg.norm(np.array(res.object_m) - frame.face_gt_m) > 0.15, i
    if not with_skeleton:
        # Without the detector and the head finder (and no skeleton ever), the face is a hand-sized
        # candidate no rule calls a face (only its outline, hair and neck at its depth, keeps it from
        # starting a track on its own).
        off = apply_patch(cfg, {"face": {"detector": {"enabled": False}, "head": {"enabled": False}},
                                "hand": {"acquire_frames": 1}})
        bare = dataclasses.replace(scene.render(0), skeleton_m=None)
        wrong = SkinNode().process(off, bare, SkeletonNode().process(off, bare))
        at_face = [c for c in wrong.candidates if np.linalg.norm(np.array(c.position_m) - bare.face_gt_m) < 0.12]
        assert at_face and all(c.reason in (None, "new and unconfirmed") for c in at_face)
        # The head finder alone (no detector) removes it.
        alone = apply_patch(off, {"face": {"head": {"enabled": True}}})
        right = SkinNode().process(alone, bare, SkeletonNode().process(alone, bare))
        assert any(c.reason == "face" for c in right.candidates)
        assert right.object_m is None or np.linalg.norm(np.array(right.object_m) - bare.face_gt_m) > 0.15


def test_detector_finds_real_faces_and_gives_their_3d_centre() -> None:
    scene = SyntheticScene("handover", "vga", 0)
    cfg = apply_patch(Config(), {"face": {"detector": {"enabled": True, "every_n_frames": 1}}})
    det = FaceDetectorNode()
    det.open()
    frame = scene.render(0)
    boxes = det.process(cfg, frame, SkeletonNode().process(cfg, frame))
    assert boxes is not None and len(boxes.boxes_px) >= 1
    centre = boxes.centres_m[0]
    assert centre is not None and np.linalg.norm(np.array(centre) - frame.face_gt_m) < 0.08
    assert det.process(apply_patch(cfg, {"face": {"detector": {"every_n_frames": 2}}}),
                       scene.render(1), None) is None  # not a due frame


def test_face_removal_drops_points_behind_the_face() -> None:
    frame = SyntheticScene("two_people", "vga", 0).render(0)
    cfg = Config()
    joints = SkeletonNode().process(cfg, frame)
    kept = SkinNode().process(cfg, frame, joints)
    other_head = frame.faces_gt_m[1]
    assert all(np.linalg.norm(np.array(c.position_m) - other_head) > 0.3 for c in kept.candidates)
    no_cut = SkinNode().process(apply_patch(cfg, {"face": {"drop_behind": False}}), frame, joints)
    assert len(no_cut.candidates) > len(kept.candidates)  # the second person's face and hands come back


def _score(rec: Recording, cfg: Config) -> tuple[int, float]:
    node, skel = SkinNode(), SkeletonNode()
    misses, errs = 0, []
    for i in range(len(rec)):
        f = rec.frame(i)
        res = node.process(cfg, f, skel.process(cfg, f))
        if res.object_m is None:
            misses += 1
        else:
            errs.append(float(np.linalg.norm(np.array(res.object_m) - f.hand_gt_m)))
    return misses, float(np.median(errs))


def test_adaptive_thresholds_follow_a_drift_that_breaks_fixed_ones() -> None:
    rec = synth_recording("lighting_drift", frames=150, seed=0)  # light skin, cool light at 3 s
    # Without the white balance (which alone takes most of a cast off: see below), so the drift
    # reaches the ranges.
    raw = {"white_balance": "none"}
    fixed_miss, _ = _score(rec, apply_patch(Config(), {"skin": {**raw, "adaptive": {"enabled": False}}}))
    adaptive = apply_patch(Config(), {"skin": {**raw, "adaptive": {"enabled": True}}})
    ada_miss, ada_err = _score(rec, adaptive)
    assert fixed_miss >= 10  # fixed thresholds lose the hand in the cool light
    assert ada_miss == 0 and ada_err < 0.015
    balanced = {"white_balance": "grey_world", "adaptive": {"enabled": False}}
    balanced_miss, _ = _score(rec, apply_patch(Config(), {"skin": balanced}))
    assert balanced_miss == 0  # with the white balance, even fixed ranges hold


def test_tuned_thresholds_stay_within_the_hard_limits() -> None:
    rec = synth_recording("lighting_drift", frames=100, seed=0)
    cfg = apply_patch(Config(), {"skin": {"adaptive": {"enabled": True, "rate": 1.0, "gate": 0.5}}})
    node, skel = SkinNode(), SkeletonNode()
    lim = cfg.skin.adaptive.limits.ycbcr
    for i in range(len(rec)):
        f = rec.frame(i)
        node.process(cfg, f, skel.process(cfg, f))
        snap = node.tuner.snapshot()["ycbcr"]
        for ch in ("y", "cr", "cb"):
            lo, hi = getattr(lim, ch)
            assert lo <= snap[ch][0] <= snap[ch][1] <= hi


def test_search_region_shrinks_the_work_and_recovers_after_a_loss() -> None:
    rec = synth_recording("hand_leaves", frames=190, seed=0)
    cfg = Config()
    node, skel = SkinNode(), SkeletonNode()
    full = rec.rgb.shape[1] * rec.rgb.shape[2]
    searched, found, roi_used = [], [], []
    for i in range(len(rec)):
        f = rec.frame(i)
        res = node.process(cfg, f, skel.process(cfg, f))
        searched.append(res.searched_px)
        found.append(res.object_m is not None)
        roi_used.append(res.roi_px is not None)
    gone = np.isnan(rec.hand_gt[:, 0])
    assert gone.any() and not gone[:30].any()
    tracked = [s for s, r in zip(searched[5:40], roi_used[5:40], strict=True) if r]
    assert tracked and np.mean(tracked) < 0.5 * full  # the region is a fraction of the frame
    first_gone = int(np.argmax(gone))
    back = first_gone + int(np.argmax(~gone[first_gone:]))
    assert not any(found[first_gone + 15:back])  # lost: nothing invented
    assert all(found[back + 5:back + 20])  # found again by the full-frame fallback
    assert any(roi_used[back + 5:back + 20])  # and tracked in a region again


def test_kalman_gives_a_filtered_estimate_with_covariance() -> None:
    rec = synth_recording("handover", frames=40, seed=1)
    node, skel = SkinNode(), SkeletonNode()
    cfg = Config()
    for i in range(len(rec)):
        f = rec.frame(i)
        res = node.process(cfg, f, skel.process(cfg, f))
    assert res.filtered_m is not None and res.covariance_m2 is not None
    cov = np.array(res.covariance_m2).reshape(3, 3)
    assert np.allclose(cov, cov.T) and np.all(np.linalg.eigvalsh(cov) > 0)
    assert np.linalg.norm(np.array(res.filtered_m) - rec.hand_gt[-1]) < 0.03


@pytest.mark.parametrize("space", ["combined"])
def test_combined_space_needs_every_space_to_agree(space: str) -> None:
    from pipeline.skin.colour import skin_mask

    px = np.array([[224, 172, 140], [200, 120, 120]], dtype=np.uint8)
    cfg = apply_patch(Config(), {"skin": {"color_space": space}}).skin
    each = {sp: skin_mask(px, sp, cfg) for sp in ("ycbcr", "hsv", "normrg")}
    both = skin_mask(px, space, cfg)
    assert both.tolist() == np.logical_and.reduce(list(each.values())).tolist()
    only_two = apply_patch(Config(), {"skin": {"color_space": "combined", "combined": ["ycbcr", "hsv"]}}).skin
    assert skin_mask(px, "combined", only_two).tolist() == (each["ycbcr"] & each["hsv"]).tolist()


def test_a_person_leaning_towards_the_robot_keeps_the_hand_at_rest_behind_the_face() -> None:
    # Random-suite episode 75 (suite seed 0): leaning towards the robot, the face 1.29 m from the
    # camera, the hand at rest beside the hip 1.72 m: more than the 0.3 m margin behind the face, but
    # within the skeleton's upper body. It is the hand nearest the robot; dropped as "behind the
    # face" before, the other hand was followed all episode.
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import run

    ep = Episode(0, 75)
    on_it = []
    for f, truth, res in run(ep, 20):
        rest = truth.hands[1]
        assert f.face_gt_m[2] + 0.3 < rest[2]  # the premise: it lies beyond the face's margin
        on_it.append(res.object_m is not None and float(np.linalg.norm(np.asarray(res.object_m) - rest)) < 0.05)
    assert np.mean(on_it) >= 0.8


def test_white_balance_finds_the_hand_under_cool_light() -> None:
    # Random-suite episode 179 (suite seed 0): bright, cool light; no pixel of the hands passes the
    # YCbCr box. With the light's cast taken off (shades of grey over the whole frame), it is found:
    # always (white_balance: grey_world), or because nothing in the frame passed without it (the
    # default cast fallback).
    from pipeline.sources.episodes import Episode
    from tests.pipeline.scenes import errors_cm, run

    ep = Episode(0, 179)
    assert ep.conditions["colour_temperature"] == "cool"

    def found(white_balance: str, fallback: bool) -> float:
        errs, n = errors_cm(run(ep, 30, patch={"skin": {"white_balance": white_balance, "cast_fallback": fallback}}))
        assert n >= 25
        return float(np.mean(np.isfinite(errs) & (errs < 5.0)))

    assert found("none", False) <= 0.1
    assert found("grey_world", False) >= 0.9
    assert found("none", True) >= 0.9


def test_the_cast_is_taken_off_only_where_nothing_passes_without_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """A whole-frame search that finds skin leaves the pixels as they are (the handover scene: not
    one frame balanced, every output as with the fallback off); one that finds none under a cool
    light takes the cast off, the searches in the region that follow keep it, and what the tuner
    and the calibration are given then is balanced as what the test classifies; under a white light
    the next whole-frame search leaves the pixels as they are again."""
    import pipeline.skin.colour as colour_mod
    from pipeline.sources.episodes import Episode

    scene = SyntheticScene("handover", "vga", 0)
    on, off = SkinNode(), SkinNode()
    cfg_off = apply_patch(Config(), {"skin": {"cast_fallback": False}})
    skel = SkeletonNode()
    for i in range(0, 40, 2):
        frame = scene.render(i)
        joints = skel.process(Config(), frame)
        a, b = on.process(Config(), frame, joints), off.process(cfg_off, frame, joints)
        assert not on.cast_off
        assert a.object_m == b.object_m and a.reason == b.reason

    calls: list[int] = []
    gains = colour_mod.grey_world_gains
    monkeypatch.setattr(colour_mod, "grey_world_gains", lambda rgb: calls.append(1) or gains(rgb))
    ep = Episode(0, 179)
    node = SkinNode()
    rois = 0
    for i in range(20):
        frame, _ = ep.render(i)
        res = node.process(Config(), dataclasses.replace(frame, skeleton_m=None))
        rois += res.roi_px is not None
        assert node.cast_off  # nothing passes without it in this light, in any frame
    assert calls and rois >= 10
    # What the tuner and the calibration are given is balanced as the colour test's pixels are.
    from pipeline.skin.colour import balance

    px = np.ascontiguousarray(frame.rgb[::40, ::40].reshape(-1, 3))
    want = balance(px, gains(frame.rgb))
    assert not np.array_equal(want, px)
    assert np.array_equal(node._balanced(Config(), frame, px), want)

    # Under a white light again the raw pixels pass about as much skin as balanced ones: a
    # whole-frame search leaves the pixels as they are again (a few specks passing would not).
    back = SkinNode()
    back.cast_off = True
    frame = scene.render(0)
    res = back.process(Config(), frame, skel.process(Config(), frame))
    assert res.roi_px is None and not back.cast_off and not res.cast_off and res.object_m is not None


def test_the_tuner_learns_the_white_balanced_pixels(monkeypatch: pytest.MonkeyPatch) -> None:
    """What the adaptive ranges learn is what the colour test classifies: the balanced pixels.
    With the red gain forced to 2, every learnt red value is even (the raw ones are not)."""
    import pipeline.skin.colour as colour_mod

    monkeypatch.setattr(colour_mod, "grey_world_gains", lambda rgb: np.array([2.0, 1.0, 1.0], np.float32))
    scene = SyntheticScene("handover", "vga", 0)
    cfg = apply_patch(Config(), {"skin": {"white_balance": "grey_world"}})
    skin, skel = SkinNode(), SkeletonNode()
    learnt: list[np.ndarray] = []
    update = skin.tuner.update

    def spy(sc: object, px: np.ndarray, **kw: object) -> None:
        learnt.append(px.copy())
        update(sc, px, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(skin.tuner, "update", spy)
    for i in range(0, 40, 2):
        frame = scene.render(i)
        skin.process(cfg, frame, skel.process(cfg, frame))
    px = np.concatenate([p for p in learnt if p.size] or [np.zeros((0, 3), np.uint8)])
    assert px.shape[0] > 50
    red = px[:, 0].astype(int)
    assert np.all((red % 2 == 0) | (red == 255))


def test_white_balance_of_no_pixels_is_no_pixels() -> None:
    from pipeline.skin.colour import balance

    empty = np.zeros((0, 3), np.uint8)
    assert balance(empty, np.array([1.2, 1.0, 0.8], np.float32)).shape == (0, 3)  # OpenCV's LUT gives None
    px = np.array([[100, 100, 100], [250, 10, 0]], np.uint8)
    assert balance(px, np.array([1.2, 1.0, 0.8], np.float32)).tolist() == [[120, 100, 80], [255, 10, 0]]

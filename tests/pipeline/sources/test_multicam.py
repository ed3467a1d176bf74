"""Several cameras on one synthetic world: the same person from each pose, the robot's arm hiding
the hand from one of them, wall-clock frames, and the multi-camera evaluation."""

from __future__ import annotations

import time

import numpy as np
import pytest

from pipeline.config import Config, apply_patch, load_config
from pipeline.geometry import quat_to_matrix
from pipeline.multicam import DEFAULT_CAMERAS, run_multicam
from pipeline.sources.scenes import MIN_VISIBLE_PX_VGA, J, SyntheticScene
from pipeline.sources.synthetic import SyntheticSource
from tests.conftest import ROOT

SIDE = ((1.6, 1.2, 1.5), (-0.541643, -0.578954, 0.445052, 0.41637))  # at the person's left


def scene(path: str, view: tuple[tuple[float, ...], tuple[float, ...]] | None = None) -> SyntheticScene:
    cfg = load_config(ROOT / path)
    if view is not None:  # the same config with the camera moved to ``view``
        cfg = apply_patch(cfg, {"robot": {"base_from_camera": {"translation_m": list(view[0]),
                                                                "rotation_xyzw": list(view[1])}}})
    b = cfg.robot.base_from_camera
    return SyntheticScene("arm_handover", "vga", 0, 30.0, cfg.robot.camera_position_m,
                          (b.translation_m, b.rotation_xyzw))


def to_base(v: tuple[tuple[float, ...], tuple[float, ...]], p_c: np.ndarray) -> np.ndarray:
    return quat_to_matrix(*v[1]) @ p_c + np.asarray(v[0])


def test_every_camera_sees_the_same_world() -> None:
    a = scene("docs/multicam/cam0.yaml")
    b = scene("docs/multicam/cam0.yaml", SIDE)
    assert np.allclose(a.robot_w, b.robot_w, atol=1e-6)  # one hand-over point
    cam0 = load_config(ROOT / "docs/multicam/cam0.yaml").robot.base_from_camera
    for i in (0, 45, 80):
        fa, fb = a.render(i), b.render(i)
        assert np.allclose(a.scenario.joints(i / 30), b.scenario.joints(i / 30))
        # The body tracker of each camera, back in the base frame, puts the head at one place.
        ha = to_base((cam0.translation_m, cam0.rotation_xyzw), fa.skeleton_m[J["head"]].astype(float))
        hb = to_base(SIDE, fb.skeleton_m[J["head"]].astype(float))
        assert np.linalg.norm(ha - hb) < 0.04


def test_the_arm_hides_the_hand_from_the_primary_camera_only() -> None:
    a = scene("docs/multicam/cam0.yaml")
    b = scene("docs/multicam/cam0.yaml", SIDE)
    hidden_a, seen_b, rest_seen_a = [], [], []
    for i in range(0, 150, 3):
        fa = a.render(i)
        b.render(i)
        left_a = a.seen.get("hand:0:left", 0) >= MIN_VISIBLE_PX_VGA
        hidden_a.append(not left_a)
        seen_b.append(b.seen.get("hand:0:left", 0) >= MIN_VISIBLE_PX_VGA)
        if i < 20:
            rest_seen_a.append(left_a)
        if not left_a:  # a depth tracker cannot see it either
            assert np.isnan(fa.skeleton_m[J["left_hand"]]).all()
    hidden_a_arr, seen_b_arr = np.array(hidden_a), np.array(seen_b)
    assert all(rest_seen_a)  # before the approach, the primary camera sees the hand
    assert 0.1 < hidden_a_arr.mean() < 0.5  # hidden in the last part of the approach
    assert seen_b_arr[hidden_a_arr].all()  # and the side camera sees it right then


def test_wall_clock_frames_show_one_moment_in_every_server() -> None:
    view = (SIDE[0], SIDE[1])
    srcs = [SyntheticSource("handover", "qvga", 0, 30.0, (0.5, 0.46, 0.49), process=True, view=view,
                            wall_clock=True) for _ in range(2)]
    try:
        for s in srcs:
            s.open()
        assert srcs[0].period_s() is None  # the worker keeps the time
        frames = [[s.read() for _ in range(4)] for s in srcs]
    finally:
        for s in srcs:
            s.close()
    now = time.time()
    for fs in frames:
        for f in fs:
            assert f.stamp_s == pytest.approx(f.seq / 30.0) and abs(now - f.stamp_s) < 5.0
    common = {f.seq for f in frames[0]} & {f.seq for f in frames[1]}
    for seq in common:  # the same moment rendered twice: the same skeleton truth
        fa = next(f for f in frames[0] if f.seq == seq)
        fb = next(f for f in frames[1] if f.seq == seq)
        assert np.array_equal(fa.hand_gt_m, fb.hand_gt_m, equal_nan=True)
    with pytest.raises(ValueError, match="worker"):
        SyntheticSource("handover", wall_clock=True)


def test_fusion_beats_each_camera_where_the_arm_hides_the_hand() -> None:
    res = run_multicam([str(ROOT / p) for p in DEFAULT_CAMERAS], frames=150, seeds=1, config=Config(), jobs=2)
    s = res["streams"]
    assert s["cam0"]["hidden_pct"] > 10 and s["cam1"]["hidden_pct"] > 10  # each camera loses the hand
    assert s["fused"]["on_hand_pct"] > max(s["cam0"]["on_hand_pct"], s["cam1"]["on_hand_pct"]) + 10
    assert s["fused"]["median_cm"] < 3.0
    assert {t["metric"] for t in res["targets"]} >= {"fused on_hand_pct"}

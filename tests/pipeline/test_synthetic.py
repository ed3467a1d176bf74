from __future__ import annotations

import numpy as np

from pipeline.config import JOINT_NAMES
from pipeline.sources.render import CAMERA_HEIGHT_M, camera_pose
from pipeline.sources.scenes import SyntheticScene


def test_same_seed_same_frames_other_seed_other_person() -> None:
    a, b = SyntheticScene("handover", "qvga", 3), SyntheticScene("handover", "qvga", 3)
    c = SyntheticScene("handover", "qvga", 4)
    fa, fb, fc = a.render(10), b.render(10), c.render(10)
    assert np.array_equal(fa.rgb, fb.rgb) and np.array_equal(fa.depth_mm, fb.depth_mm)
    assert np.array_equal(fa.skeleton_m, fb.skeleton_m)
    assert not np.array_equal(fa.rgb, fc.rgb)


def test_frame_format(scene_vga: SyntheticScene) -> None:
    f = scene_vga.render(0)
    assert f.rgb.shape == (480, 640, 3) and f.rgb.dtype == np.uint8
    assert f.depth_mm.shape == (480, 640) and f.depth_mm.dtype == np.uint16
    valid = f.depth_mm[f.depth_mm > 0]
    assert valid.min() >= 500 and valid.max() <= 4500  # sensor range
    assert (f.depth_mm == 0).mean() > 0.001  # and holes
    assert f.skeleton_m is not None and f.skeleton_m.shape == (15, 3)


def test_ground_truth_agrees_with_the_depth_image(scene_vga: SyntheticScene) -> None:
    for i in (0, 75):
        f = scene_vga.render(i)
        x, y, z = f.hand_gt_m
        u = round(float(f.K[0, 0] * x / z + f.K[0, 2]))
        v = round(float(f.K[1, 1] * y / z + f.K[1, 2]))
        window = f.depth_mm[v - 2:v + 3, u - 2:u + 3].astype(float) / 1000
        surface = np.median(window[window > 0])
        # The palm centre lies behind the visible skin, by about half the hand's thickness.
        assert 0.01 < z - surface < 0.05


def test_hand_reaches_towards_the_robot_and_back(scene_vga: SyntheticScene) -> None:
    robot = np.array([0.5, 0.46, 0.49])
    li = JOINT_NAMES.index("left_hand")
    d = [np.linalg.norm(scene_vga.joints_c(t)[li] - robot) for t in (0.5, 2.5, 3.0, 4.9)]
    assert d[1] < d[0] - 0.3 and d[2] < d[0] - 0.3 and d[3] > d[1] + 0.2


def test_camera_looks_down_from_174cm() -> None:
    R, C = camera_pose()
    assert C[2] == CAMERA_HEIGHT_M
    forward = R[:, 2]
    assert forward[2] < 0 and forward[1] > 0  # ahead and down
    assert np.allclose(R.T @ R, np.eye(3))

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.config import Config
from pipeline.messages import Frame
from pipeline.skeleton import SkeletonNode


def test_joints_pass_through_in_camera_frame(reach_frame: Frame) -> None:
    node = SkeletonNode()
    j = node.process(Config(), reach_frame)
    assert j.seq == reach_frame.seq and j.positions_m.shape == (15, 3)
    assert np.linalg.norm(j.positions_m[5] - reach_frame.hand_gt_m) < 0.03  # /left_hand
    assert node.waiting_reason is None


def test_no_tracker_gives_nan_joints_and_a_reason(reach_frame: Frame) -> None:
    node = SkeletonNode()
    j = node.process(Config(), dataclasses.replace(reach_frame, skeleton_m=None))
    assert np.isnan(j.positions_m).all() and j.get(0) is None
    assert node.waiting_reason == "no person tracked"


def test_wrong_shape_is_refused(reach_frame: Frame) -> None:
    with pytest.raises(ValueError, match=r"\(15,3\)"):
        SkeletonNode().process(Config(), dataclasses.replace(reach_frame, skeleton_m=np.zeros((14, 3))))

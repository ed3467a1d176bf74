"""Published messages in the configured output frame (``output.frame``): the camera's or the
robot base's (``robot.base_from_camera``)."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.geometry import matrix_to_quat, quat_to_matrix
from pipeline.messages import HandPose
from pipeline.offline import track_async
from pipeline.publish import output_frame, pose_message
from pipeline.sources.synthetic import synth_recording

# The camera 1.2 m above the base, 0.3 m ahead, its optical z along the base's x (a camera looking
# forward: optical x -> base -y, optical y -> base -z, optical z -> base x).
R_BC = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
T_BC = np.array([0.3, 0.0, 1.2])


BASE = {"output": {"frame": "base"}, "robot": {"base_frame_id": "base_link", "base_from_camera": {
    "translation_m": T_BC.tolist(), "rotation_xyzw": list(matrix_to_quat(R_BC))}}}


def test_quaternion_and_transform() -> None:
    assert np.allclose(quat_to_matrix(*matrix_to_quat(R_BC)), R_BC)
    of = output_frame(apply_patch(Config(), BASE))
    assert of.frame_id == "base_link"
    assert np.allclose(of.point((0.0, 0.0, 2.0)), [2.3, 0.0, 1.2])  # 2 m ahead of the camera
    assert np.allclose(of.vector((1.0, 0.0, 0.0)), [0.0, -1.0, 0.0])  # optical x is the base's -y
    cov = np.diag([1e-4, 4e-4, 9e-4])
    assert np.allclose(np.reshape(of.covariance(tuple(cov.ravel())), (3, 3)), R_BC @ cov @ R_BC.T)
    msg = pose_message(HandPose(3, 1.0, (0.1, 0.2, 1.5), "skin", "tracking", None, covariance_m2=tuple(cov.ravel()),
                                velocity_m_s=(0.0, 0.0, -0.5)), of)
    assert msg["frame_id"] == "base_link"
    assert [msg["position"][k] for k in "xyz"] == pytest.approx((R_BC @ [0.1, 0.2, 1.5] + T_BC).tolist())
    assert [msg["velocity"][k] for k in "xyz"] == pytest.approx([-0.5, 0.0, 0.0])
    # No body-tracker hand to compare with: the position rests on skin alone, and says so.
    assert msg["skeleton"] is False
    assert pose_message(HandPose(3, 1.0, (0.1, 0.2, 1.5), "skeleton", "tracking", None,
                                 skeleton_m=(0.1, 0.2, 1.5)), of)["skeleton"] is True
    assert output_frame(Config()).frame_id == "camera" and output_frame(Config()).point((1.0, 2.0, 3.0)) == (1, 2, 3)


def test_tracking_in_the_base_frame_is_the_camera_track_transformed() -> None:
    rec = synth_recording("handover", 15, 4)
    cam = asyncio.run(track_async(rec, Config()))
    base = asyncio.run(track_async(rec, apply_patch(Config(), BASE)))
    n = 0
    for c, b in zip(cam, base, strict=True):
        assert b["frame_id"] == "base_link" and c["frame_id"] == "camera"
        assert c["skeleton"] is b["skeleton"] and isinstance(c["skeleton"], bool)
        if c["position"] is None:
            assert b["position"] is None
            continue
        pc = np.array([c["position"][k] for k in "xyz"])
        pb = np.array([b["position"][k] for k in "xyz"])
        assert np.allclose(pb, R_BC @ pc + T_BC, atol=1e-9)
        n += 1
    assert n >= 10


def test_a_base_from_camera_that_is_no_rotation_is_refused() -> None:
    from pipeline.config import ConfigError, validate_config

    with pytest.raises(ConfigError, match="unit quaternion"):
        validate_config({"robot": {"base_from_camera": {"rotation_xyzw": [0, 0, 0, 2]}}})


def test_the_robot_position_may_be_given_in_the_base_frame() -> None:
    cam_cfg = Config()
    p_cam = np.asarray(cam_cfg.robot.position_m)
    base_cfg = apply_patch(Config(), {**BASE, "robot": {**BASE["robot"], "position_frame": "base",
                                                        "position_m": (R_BC @ p_cam + T_BC).tolist()}})
    assert np.allclose(base_cfg.robot.camera_position_m, p_cam)
    rec = synth_recording("handover", 12, 2)
    a = asyncio.run(track_async(rec, apply_patch(cam_cfg, {"output": {"frame": "base"}, "robot": BASE["robot"]})))
    b = asyncio.run(track_async(rec, base_cfg))
    assert [m["position"] for m in a] == [m["position"] for m in b]  # the same robot, the same choices

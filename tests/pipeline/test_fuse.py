"""FuseCore: stamp alignment, gating, covariance fusion, cameras dropping out and rejoining."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.fuse import CameraReport, CameraState, FuseCore, report_from_message

CFG = apply_patch(Config(), {"fuse": {"cameras": ["a", "b", "c"]}})
FC = CFG.fuse


def rep(cam: str, t: float, pos: Any, sigma: float | None = 0.01, vel: Any = None, received: float | None = None
        ) -> CameraReport:
    p = None if pos is None else np.asarray(pos, float)
    cov = None if sigma is None else np.eye(3) * sigma ** 2
    return CameraReport(cam, int(t * 30), t, t if received is None else received, p, cov,
                        None if vel is None else np.asarray(vel, float))


def test_two_cameras_fuse_by_covariance() -> None:
    core = FuseCore()
    core.update(rep("a", 1.0, [0.0, 0.0, 1.0], sigma=0.01), FC)
    f = core.update(rep("b", 1.0, [0.03, 0.0, 1.0], sigma=0.02), FC)
    assert f is not None and f.cameras == ("a", "b") and f.position is not None and f.covariance is not None
    # Information-weighted: weights 1/0.01^2 and 1/0.02^2 -> 0.8 / 0.2.
    assert f.position[0] == pytest.approx(0.8 * 0.0 + 0.2 * 0.03, abs=1e-4)
    assert f.covariance[0, 0] < 0.01 ** 2  # more certain than the best camera alone
    assert f.skeleton is False  # neither camera's body tracker had a hand


def test_the_fused_hand_rests_on_a_skeleton_where_a_contributing_camera_had_one() -> None:
    import dataclasses

    core = FuseCore()
    core.update(rep("a", 1.0, [0.0, 0.0, 1.0]), FC)
    f = core.update(dataclasses.replace(rep("b", 1.0, [0.01, 0.0, 1.0]), skeleton=True), FC)
    assert f is not None and f.cameras == ("a", "b") and f.skeleton is True
    # One that is rejected (far from the others) does not lend the fused hand its skeleton.
    core = FuseCore()
    core.update(rep("a", 1.0, [0.0, 0.0, 1.0]), FC)
    core.update(rep("b", 1.0, [0.01, 0.0, 1.0]), FC)
    f = core.update(dataclasses.replace(rep("c", 1.0, [0.8, 0.0, 1.0]), skeleton=True), FC)
    assert f is not None and "c" in f.rejected and f.skeleton is False


def test_an_older_report_is_moved_along_its_velocity_and_trusted_less() -> None:
    core = FuseCore()
    core.update(rep("a", 1.0, [0.0, 0.0, 1.0], vel=[1.0, 0.0, 0.0]), FC)
    f = core.update(rep("b", 1.05, [0.05, 0.0, 1.0]), FC)
    assert f is not None and f.position is not None
    assert f.position[0] == pytest.approx(0.05, abs=0.005)  # a's 50 ms old report predicted to 1.05


def test_a_camera_far_from_the_fused_track_is_rejected_and_counted() -> None:
    core = FuseCore()
    for k in range(5):
        t = 1.0 + k / 30
        core.update(rep("a", t, [0.0, 0.0, 1.0]), FC)
        f = core.update(rep("b", t, [0.01, 0.0, 1.0]), FC)
    f = core.update(rep("c", 1.0 + 5 / 30, [0.5, 0.0, 1.0]), FC)  # another person's hand
    assert f is not None and f.rejected == ("c",) and set(f.cameras) == {"a", "b"}
    assert f.position is not None and abs(f.position[0]) < 0.02
    assert core.disagreements == 1 and core.cameras["c"].rejected == 1


def test_with_no_track_the_largest_agreeing_group_wins() -> None:
    core = FuseCore()
    # Reports already in (no fusion yet, so no track): c the most certain but alone.
    core.cameras["c"] = CameraState(latest=rep("c", 1.0, [0.6, 0.0, 1.0], sigma=0.005))
    core.cameras["a"] = CameraState(latest=rep("a", 1.0, [0.0, 0.0, 1.0]))
    f = core.update(rep("b", 1.0 + 1e-3, [0.02, 0.0, 1.0]), FC)
    assert f is not None and set(f.cameras) == {"a", "b"} and f.rejected == ("c",)


def test_a_lone_jump_never_moves_a_live_track_but_a_lasting_one_does_after_the_timeout() -> None:
    core = FuseCore()
    t = 1.0
    for _ in range(10):
        core.update(rep("a", t, [0.0, 0.0, 1.0]), FC)
        t += 1 / 30
    # The only camera now reports 40 cm away: no fused position until the track times out.
    outs = []
    while t < 1.0 + 10 / 30 + FC.track_timeout_s + 0.2:
        outs.append(core.update(rep("a", t, [0.4, 0.0, 1.0]), FC))
        t += 1 / 30
    assert all(o is not None for o in outs)
    early = [o for o in outs if o is not None and o.stamp_s < 1.0 + 10 / 30 + FC.track_timeout_s - 0.05]
    assert early and all(o.position is None and o.reason == "cameras disagree with the fused track" for o in early)
    last = outs[-1]
    assert last is not None and last.position is not None and last.position[0] == pytest.approx(0.4, abs=1e-6)


def test_stale_cameras_drop_out_and_rejoin() -> None:
    core = FuseCore()
    core.update(rep("a", 1.0, [0.0, 0.0, 1.0]), FC)
    core.update(rep("b", 1.0, [0.0, 0.0, 1.0]), FC)
    f = core.update(rep("a", 1.0 + FC.max_age_s + 0.1, [0.0, 0.0, 1.0]), FC)  # b has gone quiet
    assert f is not None and f.cameras == ("a",)
    st = core.states(1.0 + FC.max_age_s + 0.1, FC)
    assert st["b"]["state"] == "stale" and st["a"]["state"] == "contributing"
    assert core.states(1.0 + FC.dead_s + 1.0, FC)["b"]["state"] == "dead"
    assert st["c"]["state"] == "waiting" and st["c"]["reason"] == "no report yet"
    f = core.update(rep("b", 1.0 + FC.max_age_s + 0.12, [0.01, 0.0, 1.0]), FC)
    assert f is not None and set(f.cameras) == {"a", "b"}


def test_reports_out_of_order_or_repeated_are_not_published() -> None:
    core = FuseCore()
    assert core.update(rep("a", 2.0, [0.0, 0.0, 1.0]), FC) is not None
    assert core.update(rep("a", 2.0, [0.0, 0.0, 1.0]), FC) is None  # the same report again
    assert core.update(rep("b", 1.9, [0.0, 0.0, 1.0]), FC) is None  # older than the last output: kept only
    f = core.update(rep("a", 2.0 + 1 / 30, [0.0, 0.0, 1.0]), FC)
    assert f is not None and set(f.cameras) == {"a", "b"}


def test_no_hand_anywhere_says_so() -> None:
    core = FuseCore()
    f = core.update(rep("a", 1.0, None), FC)
    assert f is not None and f.position is None and f.reason == "no camera sees the hand"


def _msg(frame_id: str, pos: Any = (0.1, 0.2, 1.0)) -> dict[str, Any]:
    return {"topic": "/hand_followed", "seq": 3, "stamp": 5.0, "frame_id": frame_id,
            "position": None if pos is None else dict(zip("xyz", pos, strict=True)),
            "covariance": [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 4e-4], "velocity": {"x": 0.1, "y": 0.0, "z": 0.0}}


def test_messages_in_the_base_frame_pass_and_camera_frames_are_transformed_or_refused() -> None:
    r = report_from_message("a", _msg("base_link"), 0.0, CFG)
    assert r.position is not None and np.allclose(r.position, [0.1, 0.2, 1.0]) and r.stamp_s == 5.0
    # In its optical frame, no pose known here: no position, and the reason says what to set.
    r = report_from_message("a", _msg("camera"), 0.0, CFG)
    assert r.position is None and r.reason is not None and "output.frame: base" in r.reason
    # With the camera's pose in fuse.cameras: transformed (a 90 degree turn about z, 1 m up).
    s = math.sqrt(0.5)
    cfg = apply_patch(Config(), {"fuse": {"cameras": [{"name": "a", "base_from_camera": {
        "translation_m": [0, 0, 1.0], "rotation_xyzw": [0, 0, s, s]}}]}})
    r = report_from_message("a", _msg("camera"), 0.0, cfg)
    assert r.position is not None and np.allclose(r.position, [-0.2, 0.1, 2.0])
    assert r.velocity is not None and np.allclose(r.velocity, [0.0, 0.1, 0.0])
    assert r.covariance is not None and r.covariance[0, 0] == pytest.approx(1e-4)
    assert report_from_message("a", {**_msg("base_link"), "stamp": None}, 0.0, CFG).position is None
    assert report_from_message("a", {**_msg("base_link"), "skeleton": True}, 0.0, CFG).skeleton is True
    assert report_from_message("a", {**_msg("base_link"), "skeleton": "yes"}, 0.0, CFG).skeleton is False


def test_fuse_config_validation() -> None:
    with pytest.raises(ValueError, match="unique"):
        apply_patch(Config(), {"fuse": {"cameras": ["a", "a"]}})
    with pytest.raises(ValueError, match="also a camera"):
        apply_patch(Config(), {"fuse": {"cameras": ["fused"]}})

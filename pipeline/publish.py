"""Publishers: graph messages to the topic schema of the WebSocket API, onto the bus.

Every topic uses one message shape: ``{"topic", "seq", "stamp", "frame_id", "position", "source",
"state", "reason", "covariance"}`` with ``position`` ``{"x","y","z"}`` in metres (camera optical
frame) or null and ``covariance`` the 3x3 position covariance (m^2, row-major, 9 numbers) or null.
``/object`` also carries ``filtered``: the skin branch's Kalman estimate; ``/hand_followed`` carries
``velocity`` and ``skeleton`` (whether a fresh, unfrozen body-tracker hand was there this frame).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline.bus import Bus
from pipeline.config import JOINT_NAMES, Config
from pipeline.geometry import quat_to_matrix
from pipeline.messages import HandPose, Joints, SkinResult, Vec3

JOINT_TOPICS = tuple(f"/{n}" for n in JOINT_NAMES)
TOPICS = ("/hand_followed", "/object", "/skeleton_hand", *JOINT_TOPICS)


def position(p: Vec3 | None) -> dict[str, float] | None:
    return None if p is None else {"x": p[0], "y": p[1], "z": p[2]}


@dataclass(frozen=True, eq=False)
class OutputFrame:
    """Where published positions are expressed: ``p_out = R p_camera + t`` (identity for the camera
    frame), with covariances ``R C R^T`` and velocities ``R v``."""

    frame_id: str
    R: np.ndarray | None = None  # None: the camera frame itself
    t: np.ndarray | None = None

    def point(self, p: Vec3 | None) -> Vec3 | None:
        if p is None or self.R is None or self.t is None:
            return p
        q = self.R @ np.asarray(p) + self.t
        return (float(q[0]), float(q[1]), float(q[2]))

    def vector(self, v: Vec3 | None) -> Vec3 | None:
        if v is None or self.R is None:
            return v
        q = self.R @ np.asarray(v)
        return (float(q[0]), float(q[1]), float(q[2]))

    def covariance(self, c: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if c is None or self.R is None:
            return c
        m = self.R @ np.asarray(c).reshape(3, 3) @ self.R.T
        return tuple(float(x) for x in m.ravel())


_FRAMES: dict[Any, OutputFrame] = {}


def output_frame(cfg: Config) -> OutputFrame:
    """The configured output frame (``output.frame``), built once per configuration."""
    key = (cfg.output.frame, cfg.camera.frame_id, cfg.robot.base_frame_id, cfg.robot.base_from_camera)
    out = _FRAMES.get(key)
    if out is None:
        if cfg.output.frame == "camera":
            out = OutputFrame(cfg.camera.frame_id)
        else:
            b = cfg.robot.base_from_camera
            out = OutputFrame(cfg.robot.base_frame_id, quat_to_matrix(*b.rotation_xyzw), np.asarray(b.translation_m))
        if len(_FRAMES) > 16:
            _FRAMES.clear()
        _FRAMES[key] = out
    return out




def message(topic: str, seq: int, stamp_s: float, frame_id: str, pos: Vec3 | None, source: str | None,
            state: str, reason: str | None, covariance: tuple[float, ...] | None = None) -> dict[str, Any]:
    return {"topic": topic, "seq": seq, "stamp": stamp_s, "published": time.time(), "frame_id": frame_id,
            "position": position(pos), "source": source, "state": state, "reason": reason,
            "covariance": None if covariance is None or pos is None else list(covariance)}


def waiting_message(seq: int, stamp_s: float, frame_id: str, reason: str | None) -> dict[str, Any]:
    """A ``/hand_followed`` message with no position (stalled source, a frame that failed)."""
    return pose_message(HandPose(seq, stamp_s, None, None, "waiting", reason), OutputFrame(frame_id))


def _out(frame: OutputFrame | str) -> OutputFrame:
    return frame if isinstance(frame, OutputFrame) else OutputFrame(frame)


def pose_message(pose: HandPose, frame: OutputFrame | str) -> dict[str, Any]:
    of = _out(frame)
    msg = message("/hand_followed", pose.seq, pose.stamp_s, of.frame_id, of.point(pose.position_m), pose.source,
                  pose.state, pose.reason, of.covariance(pose.covariance_m2))
    msg["velocity"] = position(of.vector(pose.velocity_m_s))
    # Was a body-tracker hand there to compare with (fresh, not frozen)? Without one the position
    # rests on skin alone, which the random suite finds far less reliable (README, "Other seeds").
    msg["skeleton"] = pose.skeleton_m is not None
    return msg


def object_message(skin: SkinResult, frame: OutputFrame | str) -> dict[str, Any]:
    of = _out(frame)
    state = "tracking" if skin.object_m is not None else "waiting"
    msg = message("/object", skin.seq, skin.stamp_s, of.frame_id, of.point(skin.object_m), "skin", state, skin.reason,
                  of.covariance(skin.covariance_m2))
    msg["filtered"] = position(of.point(skin.filtered_m))
    return msg


def joint_messages(joints: Joints, frame: OutputFrame | str) -> list[dict[str, Any]]:
    of = _out(frame)
    out = []
    for i, topic in enumerate(JOINT_TOPICS):
        p = joints.get(i)
        out.append(message(topic, joints.seq, joints.stamp_s, of.frame_id, of.point(p), "skeleton",
                           "tracking" if p is not None else "waiting", None if p is not None else "joint not tracked"))
    return out


class HandPublisher:
    """Consumes ``HandPose``; publishes ``/hand_followed`` and ``/skeleton_hand`` and passes the pose
    on (its output marks the frame as done, for lockstep). Runs on the event loop: it only formats
    dicts."""

    name = "publish_hand"
    waiting_reason = None

    def __init__(self, bus: Bus):
        self.bus = bus

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, pose: HandPose) -> HandPose:
        of = output_frame(cfg)
        self.bus.publish("/hand_followed", pose_message(pose, of))
        # The skeleton hand the selector compared with (nearest the robot, or the configured side).
        skel = pose.skeleton_m
        self.bus.publish("/skeleton_hand", message(
            "/skeleton_hand", pose.seq, pose.stamp_s, of.frame_id, of.point(skel), "skeleton",
            "tracking" if skel else "waiting", None if skel else "no skeleton hand"))
        return pose


class BranchPublisher:
    """Consumes ``SkinResult`` or ``Joints``; publishes ``/object`` or the 15 joint topics."""

    waiting_reason = None

    def __init__(self, name: str, bus: Bus):
        self.name = name
        self.bus = bus

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, item: SkinResult | Joints) -> None:
        fid = output_frame(cfg)
        if isinstance(item, Joints) and not any(self.bus.wanted(t) for t in JOINT_TOPICS):
            return  # fifteen messages a frame that no reader asked for
        msgs = [object_message(item, fid)] if isinstance(item, SkinResult) else joint_messages(item, fid)
        for m in msgs:
            self.bus.publish(m["topic"], m)

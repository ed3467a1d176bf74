"""Publishers: graph messages to the topic schema of the WebSocket API, onto the bus.

Every topic uses one message shape: ``{"topic", "seq", "stamp", "frame_id", "position", "source",
"state", "reason", "covariance"}`` with ``position`` ``{"x","y","z"}`` in metres (camera optical
frame) or null and ``covariance`` the 3x3 position covariance (m^2, row-major, 9 numbers) or null.
``/object`` also carries ``filtered``: the skin branch's Kalman estimate.
"""

from __future__ import annotations

import time
from typing import Any

from pipeline.bus import Bus
from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import HandPose, Joints, SkinResult, Vec3

JOINT_TOPICS = tuple(f"/{n}" for n in JOINT_NAMES)
TOPICS = ("/hand_followed", "/object", "/skeleton_hand", *JOINT_TOPICS)


def position(p: Vec3 | None) -> dict[str, float] | None:
    return None if p is None else {"x": p[0], "y": p[1], "z": p[2]}


def message(topic: str, seq: int, stamp_s: float, frame_id: str, pos: Vec3 | None, source: str | None,
            state: str, reason: str | None, covariance: tuple[float, ...] | None = None) -> dict[str, Any]:
    return {"topic": topic, "seq": seq, "stamp": stamp_s, "published": time.time(), "frame_id": frame_id,
            "position": position(pos), "source": source, "state": state, "reason": reason,
            "covariance": None if covariance is None or pos is None else list(covariance)}


def waiting_message(seq: int, stamp_s: float, frame_id: str, reason: str | None) -> dict[str, Any]:
    """A ``/hand_followed`` message with no position (stalled source, a frame that failed)."""
    return pose_message(HandPose(seq, stamp_s, None, None, "waiting", reason), frame_id)


def pose_message(pose: HandPose, frame_id: str) -> dict[str, Any]:
    msg = message("/hand_followed", pose.seq, pose.stamp_s, frame_id, pose.position_m, pose.source,
                  pose.state, pose.reason, pose.covariance_m2)
    msg["velocity"] = position(pose.velocity_m_s)
    return msg


def object_message(skin: SkinResult, frame_id: str) -> dict[str, Any]:
    state = "tracking" if skin.object_m is not None else "waiting"
    msg = message("/object", skin.seq, skin.stamp_s, frame_id, skin.object_m, "skin", state, skin.reason,
                  skin.covariance_m2)
    msg["filtered"] = position(skin.filtered_m)
    return msg


def joint_messages(joints: Joints, frame_id: str) -> list[dict[str, Any]]:
    out = []
    for i, topic in enumerate(JOINT_TOPICS):
        p = joints.get(i)
        out.append(message(topic, joints.seq, joints.stamp_s, frame_id, p, "skeleton",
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
        fid = cfg.camera.frame_id
        self.bus.publish("/hand_followed", pose_message(pose, fid))
        # The skeleton hand the selector compared with (nearest the robot, or the configured side).
        skel = pose.skeleton_m
        self.bus.publish("/skeleton_hand", message(
            "/skeleton_hand", pose.seq, pose.stamp_s, fid, skel, "skeleton", "tracking" if skel else "waiting",
            None if skel else "no skeleton hand"))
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
        fid = cfg.camera.frame_id
        if isinstance(item, Joints) and not any(self.bus.wanted(t) for t in JOINT_TOPICS):
            return  # fifteen messages a frame that no reader asked for
        msgs = [object_message(item, fid)] if isinstance(item, SkinResult) else joint_messages(item, fid)
        for m in msgs:
            self.bus.publish(m["topic"], m)

"""The selector: which estimate becomes ``/hand_followed``.

``prox`` is the original's rule: when the skin estimate (``/object``) and the skeleton hand are
more than ``switch_distance_m`` apart the skin wins (the tracker swaps arms, reports the elbow,
freezes); otherwise the skeleton hand is used. The rules are pure functions; ``SelectorNode``
adds the error-and-wait logic over time.
"""

from __future__ import annotations

import math

import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import HandPose, HandSource, Joints, SkinResult, Vec3

LEFT_HAND = JOINT_NAMES.index("left_hand")
RIGHT_HAND = JOINT_NAMES.index("right_hand")


def distance(a: Vec3, b: Vec3) -> float:
    return math.dist(a, b)


def skeleton_hand(joints: Joints | None, which: str, robot_m: Vec3) -> Vec3 | None:
    """The skeleton hand to compare: fixed side, or (``nearest``) the hand nearest the robot."""
    if joints is None:
        return None
    left, right = joints.get(LEFT_HAND), joints.get(RIGHT_HAND)
    if which == "left":
        return left
    if which == "right":
        return right
    hands = [h for h in (left, right) if h is not None]
    return min(hands, key=lambda h: distance(h, robot_m)) if hands else None


def prox(skin: Vec3 | None, skeleton: Vec3 | None, switch_distance_m: float) -> tuple[Vec3 | None, HandSource | None]:
    """The prox rule. With one estimate missing, the other is used; with both missing, none."""
    if skin is None:
        return (skeleton, "skeleton") if skeleton is not None else (None, None)
    if skeleton is None or distance(skin, skeleton) > switch_distance_m:
        return skin, "skin"
    return skeleton, "skeleton"


class SelectorNode:
    """Consumes a ``SkinResult`` and the latest ``Joints``; produces ``HandPose``.

    A frame with a skin hand is tracked by the prox rule. A frame without one, shortly after the
    last skin hand (less than ``health.wait_timeout_s`` of capture time), gives the skeleton hand
    only if it still agrees with that last skin hand, else no position. Longer without a skin hand
    is ``waiting``: no invented position, and the skin branch's reason. The skeleton alone never
    becomes the hand: the original published an error and waited when skin input was missing.
    """

    name = "selector"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self.selected: dict[str, int] = {"skin": 0, "skeleton": 0}
        self._last_skin: tuple[Vec3, float] | None = None

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, skin: SkinResult, joints: Joints | None = None) -> HandPose:
        sel = cfg.selector
        fresh = joints is not None and abs(skin.stamp_s - joints.stamp_s) <= sel.skeleton_max_age_s
        skel = skeleton_hand(joints, cfg.skeleton.hand, cfg.robot.position_m) if fresh else None
        if skin.object_m is not None:
            self._last_skin = (skin.object_m, skin.stamp_s)
            pos, src = prox(skin.object_m, skel, sel.switch_distance_m)
            return self._pose(skin, pos, src, "tracking", None, skel)
        since = math.inf if self._last_skin is None else skin.stamp_s - self._last_skin[1]
        if since <= cfg.health.wait_timeout_s:
            assert self._last_skin is not None
            if skel is not None and distance(skel, self._last_skin[0]) <= sel.switch_distance_m:
                return self._pose(skin, skel, "skeleton", "tracking", None, skel)
            return self._pose(skin, None, None, "tracking", f"no skin hand in this frame: {skin.reason}", skel)
        return self._pose(skin, None, None, "waiting", skin.reason or "no skin hand", skel)

    def _pose(self, skin: SkinResult, pos: Vec3 | None, src: HandSource | None, state: str, reason: str | None,
              skel: Vec3 | None) -> HandPose:
        if src is not None:
            self.selected[src] += 1
        self.waiting_reason = reason if state == "waiting" else None
        return HandPose(skin.seq, skin.stamp_s, pos, src, state, reason, skin.object_m, skel)  # type: ignore[arg-type]


def as_array(v: Vec3 | None) -> np.ndarray:
    return np.full(3, np.nan) if v is None else np.asarray(v, dtype=np.float64)

"""The selector: which estimate becomes ``/hand_followed``.

``prox`` is the original's rule: when the skin estimate (``/object``) and the skeleton hand are
more than ``switch_distance_m`` apart the skin wins (the tracker swaps arms, reports the elbow,
freezes); otherwise the skeleton hand is used. ``fusion`` keeps a sliding window of the last n
estimates from both branches, drops those far from the window's median and publishes the mean of
the rest. The rules are pure functions; ``SelectorNode`` adds the error-and-wait logic over time.
"""

from __future__ import annotations

import math
import statistics
from collections import deque

import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.geometry import median
from pipeline.messages import HandPose, HandSource, Joints, SkinResult, Vec3

LEFT_HAND = JOINT_NAMES.index("left_hand")
RIGHT_HAND = JOINT_NAMES.index("right_hand")
SKELETON_SIGMA_M = 0.03  # what a body tracker's hand joint is typically worth (for its covariance)
HIDDEN_MATCH_M = 0.05  # a skeleton hand this near one the skin branch found hidden is that hand


def distance(a: Vec3, b: Vec3) -> float:
    return math.dist(a, b)


def skeleton_hand(joints: Joints | None, which: str, robot_m: Vec3,
                  exclude: frozenset[int] = frozenset(), near: Vec3 | None = None) -> Vec3 | None:
    """The skeleton hand to compare: fixed side, or (``nearest``) the hand of the same arm as the skin
    hand ``near`` (the skeleton hand nearest it), else the one nearest the robot. Joints in
    ``exclude`` (frozen ones) count as missing."""
    if joints is None:
        return None
    left = None if LEFT_HAND in exclude else joints.get(LEFT_HAND)
    right = None if RIGHT_HAND in exclude else joints.get(RIGHT_HAND)
    if which == "left":
        return left
    if which == "right":
        return right
    hands = [h for h in (left, right) if h is not None]
    ref = robot_m if near is None else near
    return min(hands, key=lambda h: distance(h, ref)) if hands else None


def unseen(p: Vec3, hidden_hands_m: tuple[Vec3, ...]) -> bool:
    """Is skeleton hand ``p`` one the skin branch found not seen (``SkinResult.hidden_hands_m``)?"""
    return any(distance(p, h) <= HIDDEN_MATCH_M for h in hidden_hands_m)


def nearer_other_hand(joints: Joints, skin_m: Vec3, skel_m: Vec3, robot_m: Vec3, switch_distance_m: float,
                      exclude: frozenset[int], unsteady: set[int],
                      hidden_hands_m: tuple[Vec3, ...] = ()) -> Vec3 | None:
    """The other hand of a healthy skeleton when it is the hand offered and the skin hand is not: the
    skin hand agrees with the skeleton hand ``skel_m`` of its own arm (within ``switch_distance_m``:
    the skeleton holds that arm where the skin sees it), and the other hand joint, not frozen
    (``exclude``), not jittering beyond the limit (``unsteady``) and not unseen (``hidden_hands_m``:
    the skin branch's, hidden in depth, outside the image or with no skin at it; a hand
    nobody can see is not the one offered), is nearer the robot than the skin hand by more than
    ``switch_distance_m``. None otherwise (one hand joint only, or none nearer). A joint the tracker
    put on its elbow counts as the hand of that arm: that arm is raised nearer the robot (measured
    on suite seeds 0, 2, 3 and 4: leaving such joints out kept half the wrong-hand frames this
    removes, for a third of the frames it withholds from a right skin hand)."""
    if distance(skin_m, skel_m) > switch_distance_m:
        return None
    for j in (LEFT_HAND, RIGHT_HAND):
        p = None if j in exclude or j in unsteady else joints.get(j)
        if p is None or p == skel_m or unseen(p, hidden_hands_m):
            continue
        if distance(p, robot_m) < distance(skin_m, robot_m) - switch_distance_m:
            return p
    return None


def prox(skin: Vec3 | None, skeleton: Vec3 | None, switch_distance_m: float) -> tuple[Vec3 | None, HandSource | None]:
    """The prox rule. With one estimate missing, the other is used; with both missing, none."""
    if skin is None:
        return (skeleton, "skeleton") if skeleton is not None else (None, None)
    if skeleton is None or distance(skin, skeleton) > switch_distance_m:
        return skin, "skin"
    return skeleton, "skeleton"


def fuse(window: list[Vec3], outlier_m: float) -> Vec3 | None:
    """Mean of the window's estimates within ``outlier_m`` of its (per-axis) median."""
    if not window:
        return None
    pts = np.asarray(window, dtype=np.float64)
    med = median(pts)
    keep = np.linalg.norm(pts - med, axis=1) <= outlier_m
    if not keep.any():
        return None
    m = pts[keep].mean(axis=0)
    return (float(m[0]), float(m[1]), float(m[2]))


class FrozenJoints:
    """Counts how many frames each hand joint has been repeated exactly: a tracker that lost the
    arm keeps publishing the last position, which real measurement noise never does."""

    def __init__(self) -> None:
        self._last: dict[int, tuple[Vec3 | None, int]] = {}

    def update(self, joints: Joints | None, frames: int) -> frozenset[int]:
        if joints is None or frames <= 0:
            return frozenset()
        frozen = set()
        for j in (LEFT_HAND, RIGHT_HAND):
            p = joints.get(j)
            prev, count = self._last.get(j, (None, 0))
            count = count + 1 if p is not None and p == prev else 0
            self._last[j] = (p, count)
            if count >= frames - 1:
                frozen.add(j)
        return frozenset(frozen)


JITTER_WINDOW = 15  # frames (half a second at 30 Hz) over which a hand joint's jitter is measured
CHI2_3_MEDIAN = 2.366  # median of a chi-square with 3 degrees of freedom
# ... from this many second differences on (the fifth frame): a tracker's noise is several times the
# limit or a fraction of it, which the median of three already tells apart; waiting for the full
# window trusted a noisy tracker over the skin hand for its first half second.
JITTER_MIN = 3


class JointJitter:
    """How much each hand joint jitters, measured: the robust standard deviation of its noise from
    second differences over the last ``JITTER_WINDOW`` frames (from ``JITTER_MIN`` on). White noise
    of standard deviation s per axis gives second differences of variance 6 s^2 per axis; a hand's
    own acceleration adds millimetres over 1/30 s (5 m/s^2: 5.6 mm), so what is measured is the
    tracker's noise."""

    def __init__(self) -> None:
        self._hist: dict[int, deque[np.ndarray]] = {}
        self._d2: dict[int, deque[float]] = {}
        self._stamp: float | None = None

    def update(self, joints: Joints | None) -> dict[int, float]:
        """Per hand joint, its measured jitter (m); absent until a window has been seen."""
        if joints is None:
            self._hist.clear()
            self._d2.clear()
            self._stamp = None
            return {}
        if joints.stamp_s != self._stamp:  # the same skeleton message twice is not a new sample
            self._stamp = joints.stamp_s
            for j in (LEFT_HAND, RIGHT_HAND):
                p = joints.get(j)
                if p is None:
                    self._hist.pop(j, None)
                    self._d2.pop(j, None)
                    continue
                h = self._hist.setdefault(j, deque(maxlen=3))
                h.append(np.asarray(p, dtype=np.float64))
                if len(h) == 3:
                    d2 = h[2] - 2.0 * h[1] + h[0]
                    self._d2.setdefault(j, deque(maxlen=JITTER_WINDOW)).append(float(d2 @ d2))
        return {j: math.sqrt(statistics.median(q) / (6.0 * CHI2_3_MEDIAN))
                for j, q in self._d2.items() if len(q) >= JITTER_MIN}


class SelectorNode:
    """Consumes a ``SkinResult`` and the latest ``Joints``; produces ``HandPose``.

    A frame with a skin hand is selected by the configured rule. A frame without one, shortly after
    the last skin hand (less than ``health.wait_timeout_s`` of capture time), gives the skeleton
    hand only if it still agrees with that last skin hand and is not unseen (``SkinResult.hidden_hands_m``:
    hidden in the depth image, or no skin found at it), else no position. Longer without a skin
    hand is ``waiting``: no invented position, and the skin branch's reason. The skeleton alone never
    becomes the hand: the original published an error and waited when skin input was missing.
    """

    name = "selector"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self.selected: dict[str, int] = {"skin": 0, "skeleton": 0, "fused": 0}
        self.skin_only = 0  # positions published with no body-tracker hand to compare with
        self._last_skin: tuple[Vec3, float] | None = None
        self._last_withheld = False  # the last skin hand was not the hand offered (``nearer_other_hand``)
        self._frozen = FrozenJoints()
        self._jitter = JointJitter()
        self._window: deque[Vec3] = deque()

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, skin: SkinResult, joints: Joints | None = None) -> HandPose:
        sel = cfg.selector
        fresh = joints is not None and abs(skin.stamp_s - joints.stamp_s) <= sel.skeleton_max_age_s
        frozen = self._frozen.update(joints if fresh else None, sel.frozen_frames)
        # The 10 cm rule compares the skin hand (this frame's, else the last one) with the skeleton hand
        # of the same arm: the other hand of a healthy skeleton is no evidence against it.
        near = skin.object_m if skin.object_m is not None else (self._last_skin[0] if self._last_skin else None)
        skel = skeleton_hand(joints, cfg.skeleton.hand, cfg.robot.camera_position_m, frozen, near) if fresh else None
        # A skeleton hand that jitters more than ``skeleton_jitter_m`` is not more precise than the skin
        # hand it agrees with: the 10 cm rule then keeps the skin hand.
        jitter = self._jitter.update(joints if fresh else None)
        limit = sel.skeleton_jitter_m
        unsteady = {j for j, v in jitter.items() if limit > 0 and v > limit}
        noisy = skel is not None and joints is not None and any(joints.get(j) == skel for j in unsteady)
        rule_skel = None if noisy else skel
        if self._window.maxlen != sel.fusion.window:
            self._window = deque(self._window, maxlen=sel.fusion.window)
        if skin.object_m is not None:
            self._last_skin = (skin.object_m, skin.stamp_s)
            offered = None if noisy or skel is None or joints is None else nearer_other_hand(
                joints, skin.object_m, skel, cfg.robot.camera_position_m, sel.switch_distance_m, frozen, unsteady,
                skin.hidden_hands_m)
            self._last_withheld = offered is not None
            if offered is not None:
                robot = cfg.robot.camera_position_m
                nearer = distance(skin.object_m, robot) - distance(offered, robot)
                why = (f"the skin hand is not the hand offered: a healthy skeleton agrees with it and puts the "
                       f"other hand {nearer:.2f} m nearer the robot, in view, where the skin branch follows no hand")
                return self._pose(cfg, skin, None, None, "tracking", why, skel)
            if sel.mode == "fusion":
                self._window.append(skin.object_m)
                if rule_skel is not None:
                    self._window.append(rule_skel)
                fused = fuse(list(self._window), sel.fusion.outlier_m)
                pos: Vec3 | None = fused if fused is not None else skin.object_m
                src: HandSource | None = "fused" if fused is not None else "skin"
            else:
                pos, src = prox(skin.object_m, rule_skel, sel.switch_distance_m)
            return self._pose(cfg, skin, pos, src, "tracking", None, skel)
        since = math.inf if self._last_skin is None else skin.stamp_s - self._last_skin[1]
        if since <= cfg.health.wait_timeout_s:
            assert self._last_skin is not None
            # ... unless the depth image shows that hand hidden (behind the back, behind a box, out of
            # the frame): a hand nobody can see is not published on the tracker's word alone.
            hidden = skel is not None and unseen(skel, skin.hidden_hands_m)
            # ... nor where the last skin hand was not the hand offered: its arm's joint is not either.
            if (skel is not None and not hidden and not self._last_withheld
                    and distance(skel, self._last_skin[0]) <= sel.switch_distance_m):
                return self._pose(cfg, skin, skel, "skeleton", "tracking", None, skel)
            why = f"no skin hand in this frame: {skin.reason}" + (
                "; the skeleton's hand is not seen (hidden behind a nearer surface, outside the image, "
                "or no skin at it)" if hidden else "")
            return self._pose(cfg, skin, None, None, "tracking", why, skel)
        self._window.clear()
        return self._pose(cfg, skin, None, None, "waiting", skin.reason or "no skin hand", skel)

    def _pose(self, cfg: Config, skin: SkinResult, pos: Vec3 | None, src: HandSource | None, state: str,
              reason: str | None, skel: Vec3 | None) -> HandPose:
        if src is not None:
            self.selected[src] += 1
            self.skin_only += skel is None
        self.waiting_reason = reason if state == "waiting" else None
        cov: tuple[float, ...] | None = None
        if src in ("skin", "fused"):
            cov = skin.covariance_m2
        elif src == "skeleton":
            cov = tuple(float(x) for x in (np.eye(3) * SKELETON_SIGMA_M**2).ravel())
        return HandPose(skin.seq, skin.stamp_s, pos, src, state, reason, skin.object_m, skel,  # type: ignore[arg-type]
                        cov, skin.velocity_m_s if pos is not None else None)

"""Typed messages that flow along the graph's edges.

Units are in the names: metres (``_m``), millimetres (``_mm``), seconds (``_s``). Positions are in
the camera optical frame (REP 103: x right, y down, z forward). Arrays are never written after a
message is built: a message is shared by every consumer of its slot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

Vec3 = tuple[float, float, float]
HandSource = Literal["skin", "skeleton", "fused"]
HandState = Literal["tracking", "waiting"]


def vec3(a: np.ndarray | Sequence[float] | None) -> Vec3 | None:
    """A finite 3-vector as a tuple of floats, or None when absent or not finite. (Called a few
    dozen times a frame: plain floats and ``math.isfinite``, not numpy, for three numbers.)"""
    if a is None:
        return None
    vals = a.reshape(3).tolist() if isinstance(a, np.ndarray) else list(a)
    if len(vals) != 3:
        raise ValueError(f"expected 3 values, got {len(vals)}")
    x, y, z = float(vals[0]), float(vals[1]), float(vals[2])
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return None
    return (x, y, z)


@dataclass(frozen=True, eq=False)
class Frame:
    """One registered RGB-D frame from a source.

    ``rgb`` uint8 (H,W,3) in RGB order; ``depth_mm`` uint16 (H,W), 0 = no reading; ``K`` (3,3)
    pinhole intrinsics; ``skeleton_m`` float32 (15,3) with NaN for untracked joints, or None when
    the source carries no body tracker. Ground truth is for evaluation only: no node reads it.
    """

    seq: int
    stamp_s: float
    rgb: np.ndarray
    depth_mm: np.ndarray
    K: np.ndarray
    skeleton_m: np.ndarray | None = None
    hand_gt_m: np.ndarray | None = None
    face_gt_m: np.ndarray | None = None
    faces_gt_m: np.ndarray | None = None  # (F,3): every person's head centre

    @property
    def shape(self) -> tuple[int, int]:
        h, w = self.depth_mm.shape
        return int(h), int(w)


@dataclass(frozen=True, eq=False)
class Joints:
    """The 15 body-tracker joints (order of ``config.JOINT_NAMES``), NaN where not tracked."""

    seq: int
    stamp_s: float
    positions_m: np.ndarray  # (15, 3) float64

    def get(self, index: int) -> Vec3 | None:
        return vec3(self.positions_m[index])


CandidateStatus = Literal["followed", "hand", "rejected"]


@dataclass(frozen=True)
class Candidate:
    """One hand hypothesis of a frame: its palm-centre estimate, evidence and verdict.

    ``status``: ``followed`` (published as ``/object``), ``hand`` (a confirmed hand that is not the
    followed one, e.g. the other hand) or ``rejected``, with ``reason``: ``face``, ``flat``, ``too
    big``, ``too small``, ``not on an arm``, ``on the forearm``, ``leads into a hand``, ``cut by the image border``,
    ``patchy`` (the followed hand let go: skin only in parts, clothing) or ``new and unconfirmed``.
    ``score`` (0-1) is how hand-like its evidence is; ``size_m`` its extents along its principal axes;
    ``extremity`` whether it is the tip of a larger skin region (a bare forearm, a skin-coloured sleeve).
    """

    position_m: Vec3
    points: int
    bbox_px: tuple[int, int, int, int]
    distance_to_robot_m: float
    size_m: Vec3 = (0.0, 0.0, 0.0)
    status: CandidateStatus = "rejected"
    reason: str | None = None
    score: float = 0.0
    track: int | None = None
    extremity: bool = False
    arm_distance_m: float | None = None
    detail: str | None = None  # the reason in more words (sizes, distances)


@dataclass(frozen=True)
class SkinResult:
    """The skin branch's output for one frame: ``/object`` (or None, with the reason)."""

    seq: int
    stamp_s: float
    object_m: Vec3 | None
    candidates: tuple[Candidate, ...] = ()
    skin_points: int = 0
    depth_points: int = 0
    face_removed_points: int = 0
    reason: str | None = None
    filtered_m: Vec3 | None = None  # Kalman posterior of the hand
    velocity_m_s: Vec3 | None = None  # its velocity
    covariance_m2: tuple[float, ...] | None = None  # its 3x3 position covariance, row-major
    roi_px: tuple[int, int, int, int] | None = None  # search region (u0, v0, u1, v1); None = full frame
    searched_px: int = 0  # pixels the depth band was taken from
    removed_clusters: int = 0  # candidates rejected (face, flat, too big, ...)
    heads_m: tuple[Vec3, ...] = ()  # every head removed from the skin points this frame
    # The skeleton hand joints that cannot be seen: the depth image shows them behind a nearer surface
    # or outside the image (``depth.hidden_at``), or the search looked there and found no skin at them
    # (``node.SEEN_SKIN_M``). The selector never publishes one unseen, nor holds one against the skin
    # hand (``select.nearer_other_hand``). With a skin hand, only the joints nearer the robot than it
    # by ``selector.switch_distance_m`` are looked at (the others are never asked about).
    hidden_hands_m: tuple[Vec3, ...] = ()
    # The light's colour cast was taken off for this frame's colour test (``skin.cast_fallback``:
    # a whole-frame search found no skin without it).
    cast_off: bool = False
    # The depth noise the shape rules took off, against the Kinect-class model (``skin.depth_noise``:
    # measured on the sensor's images, or configured).
    depth_noise: float = 1.0


@dataclass(frozen=True)
class HandPose:
    """``/hand_followed`` for one frame: the selected position, or None with the reason."""

    seq: int
    stamp_s: float
    position_m: Vec3 | None
    source: HandSource | None
    state: HandState
    reason: str | None = None
    skin_m: Vec3 | None = None
    skeleton_m: Vec3 | None = None
    covariance_m2: tuple[float, ...] | None = None
    velocity_m_s: Vec3 | None = None  # the hand's velocity (skin branch's Kalman filter)


def frame_problem(frame: object) -> str | None:
    """Why a frame cannot be processed (wrong types, shapes, sizes), or None when it can."""
    if not isinstance(frame, Frame):
        return f"not a Frame: {type(frame).__name__}"
    rgb, depth, K = frame.rgb, frame.depth_mm, frame.K
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        return f"rgb must be (H,W,3) uint8, got {getattr(rgb, 'shape', '?')} {getattr(rgb, 'dtype', '?')}"
    if not isinstance(depth, np.ndarray) or depth.ndim != 2 or depth.dtype != np.uint16:
        return f"depth must be (H,W) uint16, got {getattr(depth, 'shape', '?')} {getattr(depth, 'dtype', '?')}"
    if depth.shape != rgb.shape[:2]:
        return f"depth {depth.shape} and rgb {rgb.shape[:2]} differ in size (not registered)"
    if min(depth.shape) < 8:
        return f"frame too small: {depth.shape}"
    if not isinstance(K, np.ndarray) or K.shape != (3, 3) or not np.isfinite(K).all() or K[0, 0] <= 0 or K[1, 1] <= 0:
        return "K must be a finite (3,3) pinhole matrix with positive focal lengths"
    if frame.skeleton_m is not None and np.shape(frame.skeleton_m) != (15, 3):
        return f"skeleton must be (15,3), got {np.shape(frame.skeleton_m)}"
    if not np.isfinite(frame.stamp_s):
        return "stamp is not finite"
    return None

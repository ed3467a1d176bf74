"""Rotations as quaternions (x, y, z, w) and matrices: for tf, the robot base frame and outputs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["dist", "matrix_to_quat", "median", "quat_to_matrix"]


def dist(a: Any, b: Any) -> float:
    """``float(np.linalg.norm(a - b))`` for two points, the same number to the bit (norm is the
    square root of the difference's dot product with itself, in its dtype), at half the cost of
    norm's generic checks: the identity step and the evidence measure dozens of these a frame."""
    d = np.subtract(a, b)
    s = d.dot(d)
    return math.sqrt(s) if d.dtype == np.float64 else float(np.sqrt(s))


def median(a: np.ndarray) -> Any:
    """``np.median(a, axis=0)`` for an array without NaN (a candidate's points, one coordinate of
    them, chromaticities), the same number to the bit: one partition, then the middle element or the
    mean of the two middle ones in the dtype numpy's median computes it in (float64 for integers).
    Without median's generic wrapping and NaN check it costs about a third: the hypotheses take a few
    of these a frame, each of a few hundred points."""
    n = a.shape[0]
    if n == 0:
        return np.median(a, axis=0)  # numpy's own answer (NaN, with its warning)
    h = n // 2
    if n % 2:
        mid = np.partition(a, h, axis=0)[h]
        return mid.astype(np.float64) if a.dtype.kind in "biu" else mid
    part = np.partition(a, (h - 1, h), axis=0)
    lo, hi = part[h - 1], part[h]
    if a.dtype.kind in "biu":
        lo, hi = lo.astype(np.float64), hi.astype(np.float64)
    return (lo + hi) / 2


def quat_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if n == 0:
        raise ValueError("zero quaternion")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quat(r: np.ndarray) -> tuple[float, float, float, float]:
    w = np.sqrt(max(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.copysign(np.sqrt(max(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2, r[2, 1] - r[1, 2])
    y = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2, r[0, 2] - r[2, 0])
    z = np.copysign(np.sqrt(max(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2, r[1, 0] - r[0, 1])
    return float(x), float(y), float(z), float(w)

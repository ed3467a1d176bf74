"""Rotations as quaternions (x, y, z, w) and matrices: for tf, the robot base frame and outputs."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["dist", "matrix_to_quat", "quat_to_matrix"]


def dist(a: Any, b: Any) -> float:
    """``float(np.linalg.norm(a - b))`` for two points, the same number to the bit (norm is the
    square root of the difference's dot product with itself, in its dtype), at half the cost of
    norm's generic checks: the identity step and the evidence measure dozens of these a frame."""
    d = np.subtract(a, b)
    s = d.dot(d)
    return math.sqrt(s) if d.dtype == np.float64 else float(np.sqrt(s))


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

"""Face removal by the /head joint: skin near the head is the face (or neck), never the hand."""

from __future__ import annotations

import numpy as np


def outside_head(points: np.ndarray, head_m: tuple[float, float, float], radius_m: float) -> np.ndarray:
    """Boolean (M,) mask of points farther than ``radius_m`` from the head joint."""
    d = points - np.asarray(head_m, dtype=np.float32)
    return np.einsum("ij,ij->i", d, d) > np.float32(radius_m * radius_m)

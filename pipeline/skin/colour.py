"""Skin-colour thresholds in three colour spaces, on a list of RGB pixels (not a whole image).

The pixels are those that survived depth segmentation, so the conversion cost follows the depth
band, not the frame size. OpenCV converts an (M,1,3) array exactly as it would an image.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from pipeline.config import SkinConfig

COLOR_SPACES = ("ycbcr", "hsv", "normrg")


def _bounds(*ranges: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([max(0, math.ceil(r[0])) for r in ranges], dtype=np.uint8)
    hi = np.array([min(255, math.floor(r[1])) for r in ranges], dtype=np.uint8)
    return lo, hi


def skin_mask(pixels_rgb: np.ndarray, space: str, cfg: SkinConfig) -> np.ndarray:
    """Boolean (M,) mask of the (M,3) uint8 RGB pixels that are skin in ``space``."""
    if pixels_rgb.ndim != 2 or pixels_rgb.shape[1] != 3 or pixels_rgb.dtype != np.uint8:
        raise ValueError(f"pixels must be (M,3) uint8, got {pixels_rgb.shape} {pixels_rgb.dtype}")
    if pixels_rgb.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    img = np.ascontiguousarray(pixels_rgb).reshape(-1, 1, 3)
    if space == "ycbcr":
        conv = cv2.cvtColor(img, cv2.COLOR_RGB2YCrCb)  # channel order Y, Cr, Cb
        lo, hi = _bounds(cfg.ycbcr.y, cfg.ycbcr.cr, cfg.ycbcr.cb)
    elif space == "hsv":
        conv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)  # H in 0-180
        lo, hi = _bounds(cfg.hsv.h, cfg.hsv.s, cfg.hsv.v)
    elif space == "normrg":
        p = pixels_rgb.astype(np.float32)
        total = p.sum(axis=1)
        total[total == 0] = 1.0
        r = p[:, 0] / total
        g = p[:, 1] / total
        (r0, r1), (g0, g1) = cfg.normrg.r, cfg.normrg.g
        return (r >= r0) & (r <= r1) & (g >= g0) & (g <= g1)
    else:
        raise ValueError(f"unknown colour space {space!r} (one of {', '.join(COLOR_SPACES)})")
    return cv2.inRange(conv, lo, hi).reshape(-1) > 0

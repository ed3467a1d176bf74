"""Skin-colour thresholds in three colour spaces, on a list of RGB pixels (not a whole image).

The pixels are those that survived depth segmentation, so the conversion cost follows the depth
band, not the frame size. OpenCV converts an (M,1,3) array exactly as it would an image.

Every space is three channels with a [low, high] range each: YCbCr is (Y, Cr, Cb) and HSV is
(H, S, V) in OpenCV's 0-255 units (hue 0-180); normalised RG is (r, g, -) with r, g in 0-1 and
the third channel unused. A pixel is skin when all three channels are in range.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from pipeline.config import HSVConfig, NormRGConfig, SkinConfig, YCbCrConfig

COLOR_SPACES = ("ycbcr", "hsv", "normrg")
FULL_SCALE = {"ycbcr": 255.0, "hsv": 255.0, "normrg": 1.0}

Ranges = tuple[np.ndarray, np.ndarray]  # (lo, hi), each (3,) float64


def config_ranges(space: str, cfg: SkinConfig | YCbCrConfig | HSVConfig | NormRGConfig) -> Ranges:
    """The [low, high] per channel of ``space`` from a SkinConfig or a per-space config."""
    if space not in COLOR_SPACES:
        raise ValueError(f"unknown colour space {space!r} (one of {', '.join(COLOR_SPACES)})")
    sub: Any = getattr(cfg, space) if isinstance(cfg, SkinConfig) else cfg
    if space == "ycbcr":
        rs = [sub.y, sub.cr, sub.cb]
    elif space == "hsv":
        rs = [sub.h, sub.s, sub.v]
    elif space == "normrg":
        rs = [sub.r, sub.g, (0.0, 1.0)]
    else:
        raise ValueError(f"unknown colour space {space!r} (one of {', '.join(COLOR_SPACES)})")
    lo = np.array([r[0] for r in rs], dtype=np.float64)
    hi = np.array([r[1] for r in rs], dtype=np.float64)
    return lo, hi


def channels(pixels_rgb: np.ndarray, space: str) -> np.ndarray:
    """(M,3) channel values of ``space``: uint8 for ycbcr/hsv (OpenCV order Y,Cr,Cb / H,S,V),
    float32 for normrg (r, g, 0)."""
    if pixels_rgb.ndim != 2 or pixels_rgb.shape[1] != 3 or pixels_rgb.dtype != np.uint8:
        raise ValueError(f"pixels must be (M,3) uint8, got {pixels_rgb.shape} {pixels_rgb.dtype}")
    if space == "ycbcr":
        return cv2.cvtColor(np.ascontiguousarray(pixels_rgb).reshape(-1, 1, 3), cv2.COLOR_RGB2YCrCb).reshape(-1, 3)
    if space == "hsv":
        return cv2.cvtColor(np.ascontiguousarray(pixels_rgb).reshape(-1, 1, 3), cv2.COLOR_RGB2HSV).reshape(-1, 3)
    if space == "normrg":
        p = pixels_rgb.astype(np.float32)
        total = p.sum(axis=1, keepdims=True)
        total[total == 0] = 1.0
        out = p / total
        out[:, 2] = 0.0
        return out
    raise ValueError(f"unknown colour space {space!r} (one of {', '.join(COLOR_SPACES)})")


def in_ranges(ch: np.ndarray, ranges: Ranges) -> np.ndarray:
    """Boolean (M,) mask of channel rows inside [lo, hi] on every channel."""
    lo, hi = ranges
    if ch.dtype == np.uint8:
        lo8 = np.clip(np.ceil(lo), 0, 255).astype(np.uint8)
        hi8 = np.clip(np.floor(hi), 0, 255).astype(np.uint8)
        if (lo8 > hi8).any():
            return np.zeros(ch.shape[0], dtype=bool)
        return cv2.inRange(ch.reshape(-1, 1, 3), lo8, hi8).reshape(-1) > 0
    return np.all((ch >= lo.astype(np.float32)) & (ch <= hi.astype(np.float32)), axis=1)


def spaces_of(cfg: SkinConfig) -> tuple[str, ...]:
    """The colour spaces a configuration tests: one, or every space of ``combined``."""
    return tuple(dict.fromkeys(cfg.combined)) if cfg.color_space == "combined" else (cfg.color_space,)


def skin_mask(pixels_rgb: np.ndarray, space: str, cfg: SkinConfig,
              ranges: dict[str, Ranges] | None = None) -> np.ndarray:
    """Boolean (M,) mask of the (M,3) uint8 RGB pixels that are skin in ``space`` (or ``combined``).

    ``ranges`` overrides the configured ranges per space (the adaptive tuner's values)."""
    spaces = spaces_of(cfg) if space == "combined" else (space,)
    if pixels_rgb.ndim != 2 or pixels_rgb.shape[1] != 3 or pixels_rgb.dtype != np.uint8:
        raise ValueError(f"pixels must be (M,3) uint8, got {pixels_rgb.shape} {pixels_rgb.dtype}")
    mask = np.ones(pixels_rgb.shape[0], dtype=bool)
    if pixels_rgb.shape[0] == 0:
        return mask
    for sp in spaces:
        r = ranges[sp] if ranges is not None and sp in ranges else config_ranges(sp, cfg)
        mask &= in_ranges(channels(pixels_rgb, sp), r)
    return mask


def grey_world_gains(rgb: np.ndarray, step: int = 8, p: float = 6.0) -> np.ndarray:
    """Per-channel gains that make the frame's shades-of-grey mean (Minkowski p-norm, Finlayson and
    Trezzi 2004) neutral: a colour cast of the light is taken off before the skin test."""
    sub = rgb[::step, ::step].reshape(-1, 3).astype(np.float32)
    sub = sub[(sub.max(axis=1) < 250) & (sub.sum(axis=1) > 30)]  # clipped and black pixels say nothing
    if sub.shape[0] < 50:
        return np.ones(3, dtype=np.float32)
    m = np.power(np.mean(np.power(sub / 255.0, p), axis=0), 1.0 / p)
    g = m.mean() / np.maximum(m, 1e-3)
    return np.clip(g, 0.5, 2.0).astype(np.float32)


def balance(pixels_rgb: np.ndarray, gains: np.ndarray | None) -> np.ndarray:
    """The (M,3) uint8 pixels with the white-balance ``gains`` applied (None: unchanged)."""
    if gains is None:
        return pixels_rgb
    return np.clip(pixels_rgb.astype(np.float32) * gains, 0, 255).astype(np.uint8)

"""Skin-colour thresholds in three colour spaces, on a list of RGB pixels (not a whole image).

The pixels are those that survived depth segmentation, so the conversion cost follows the depth
band, not the frame size. OpenCV converts a (1,M,3) array exactly as it would an image: one row of M
pixels (an (M,1,3) column converts the same values 10-25x more slowly, one call per row).

Every space is three channels with a [low, high] range each: YCbCr is (Y, Cr, Cb) and HSV is
(H, S, V) in OpenCV's 0-255 units (hue 0-180); normalised RG is (r, g, -) with r, g in 0-1 and
the third channel unused. A pixel is skin when all three channels are in range.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pipeline.config import HSVConfig, NormRGConfig, SkinConfig, YCbCrConfig

COLOR_SPACES = ("ycbcr", "hsv", "normrg")  # the threshold boxes; "model" and "kovac" have no ranges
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
        return cv2.cvtColor(np.ascontiguousarray(pixels_rgb).reshape(1, -1, 3), cv2.COLOR_RGB2YCrCb).reshape(-1, 3)
    if space == "hsv":
        return cv2.cvtColor(np.ascontiguousarray(pixels_rgb).reshape(1, -1, 3), cv2.COLOR_RGB2HSV).reshape(-1, 3)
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
        return cv2.inRange(ch.reshape(1, -1, 3), lo8, hi8).reshape(-1) > 0
    return np.all((ch >= lo.astype(np.float32)) & (ch <= hi.astype(np.float32)), axis=1)


def spaces_of(cfg: SkinConfig) -> tuple[str, ...]:
    """The threshold boxes a configuration tests: one, every space of ``combined``, or none (the
    trained model and the fixed rule have no ranges to tune)."""
    if cfg.color_space == "combined":
        return tuple(dict.fromkeys(cfg.combined))
    return (cfg.color_space,) if cfg.color_space in COLOR_SPACES else ()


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
    if space == "model":
        return model_llr(pixels_rgb) > cfg.model.threshold
    if space == "kovac":
        return kovac(pixels_rgb)
    for sp in spaces:
        r = ranges[sp] if ranges is not None and sp in ranges else config_ranges(sp, cfg)
        mask &= in_ranges(channels(pixels_rgb, sp), r)
    return mask


@lru_cache(maxsize=4)
def _powers(p: float) -> np.ndarray:
    return np.power(np.arange(256, dtype=np.float64) / 255.0, p)


def grey_world_gains(rgb: np.ndarray, step: int = 8, p: float = 6.0) -> np.ndarray:
    """Per-channel gains that make the frame's shades-of-grey mean (Minkowski p-norm, Finlayson and
    Trezzi 2004) neutral: a colour cast of the light is taken off before the skin test."""
    sub = rgb[::step, ::step].reshape(-1, 3)
    ch = [sub[:, 0], sub[:, 1], sub[:, 2]]  # per-channel columns: reductions over axis 1 of width 3 are slow
    brightest = np.maximum(np.maximum(ch[0], ch[1]), ch[2])
    total = ch[0].astype(np.int16) + ch[1] + ch[2]
    keep = (brightest < 250) & (total > 30)  # clipped and black pixels say nothing
    n = int(keep.sum())
    if n < 50:
        return np.ones(3, dtype=np.float32)
    # x**p through a 256-entry table and a histogram per channel: the same sum, no per-pixel powers.
    table = _powers(p)
    m = np.array([np.bincount(c[keep], minlength=256) @ table for c in ch]) / n
    m = np.power(m, 1.0 / p)
    g = m.mean() / np.maximum(m, 1e-3)
    return np.clip(g, 0.5, 2.0).astype(np.float32)


def white_balance_gains(image_rgb: np.ndarray, cfg: SkinConfig, cast_off: bool = False) -> np.ndarray | None:
    """The gains the colour test applies on this image (None: none): what ``cfg.white_balance``
    asks for, or grey world where the skin branch took the light's cast off (``cast_off``: the
    cast fallback, ``SkinResult.cast_off``)."""
    return grey_world_gains(image_rgb) if cfg.white_balance == "grey_world" or cast_off else None


def white_balanced(image_rgb: np.ndarray, pixels_rgb: np.ndarray, cfg: SkinConfig,
                   cast_off: bool = False) -> np.ndarray:
    """``pixels_rgb`` (taken from ``image_rgb``) balanced as the colour test sees them
    (``white_balance_gains``)."""
    return balance(pixels_rgb, white_balance_gains(image_rgb, cfg, cast_off))


def balance(pixels_rgb: np.ndarray, gains: np.ndarray | None) -> np.ndarray:
    """The (M,3) uint8 pixels with the white-balance ``gains`` applied (None: unchanged): one table
    lookup per channel."""
    if gains is None or pixels_rgb.shape[0] == 0:  # (OpenCV's LUT returns None on an empty array)
        return pixels_rgb
    lut = np.clip(np.arange(256, dtype=np.float32)[:, None] * np.asarray(gains, np.float32)[None, :], 0, 255)
    lut = lut.astype(np.uint8).reshape(1, 256, 3)
    px = np.ascontiguousarray(pixels_rgb)
    return cv2.LUT(px.reshape(1, -1, 3), lut).reshape(px.shape)


# -- the trained model (scripts/train_skin_model.py) and the per-person calibration ----------------

MODEL_PATH = Path(__file__).resolve().parent / "models" / "skin_lut.npz"


@lru_cache(maxsize=1)
def _lut() -> tuple[np.ndarray, float]:
    with np.load(MODEL_PATH, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        return data["llr"].astype(np.float32) / np.float32(meta["scale"]), float(meta["scale"])


def model_info() -> dict[str, Any]:
    """What the shipped model was trained on (source, licence, held-out scores)."""
    with np.load(MODEL_PATH, allow_pickle=False) as data:
        return dict(json.loads(str(data["meta"])))


def ycrcb(pixels_rgb: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(np.ascontiguousarray(pixels_rgb).reshape(1, -1, 3), cv2.COLOR_RGB2YCrCb).reshape(-1, 3)


def model_llr(pixels_rgb: np.ndarray, ycc: np.ndarray | None = None) -> np.ndarray:
    """Log-likelihood ratio (nats) of skin against not skin for each (M,3) uint8 RGB pixel: a lookup
    in the (Y, Cr, Cb) histogram table trained from the UCI skin data set."""
    lut, _ = _lut()
    c = ycrcb(pixels_rgb) if ycc is None else ycc
    yb, cb = lut.shape[0], lut.shape[1]
    return lut[(c[:, 0].astype(np.int32) * yb) >> 8, (c[:, 1].astype(np.int32) * cb) >> 8,
               (c[:, 2].astype(np.int32) * cb) >> 8]


def kovac(pixels_rgb: np.ndarray) -> np.ndarray:
    """The fixed RGB rule of Kovac, Peer and Solina (2003), uniform daylight: a baseline to compare."""
    p = pixels_rgb.astype(np.int16)
    r, g, b = p[:, 0], p[:, 1], p[:, 2]
    return ((r > 95) & (g > 40) & (b > 20) & (p.max(axis=1) - p.min(axis=1) > 15) & (np.abs(r - g) > 15)
            & (r > g) & (r > b))


@dataclass(frozen=True)
class PersonModel:
    """One person's skin colour as seen in this light: a Gaussian over (Cr, Cb)."""

    mean: tuple[float, float]
    cov: tuple[float, float, float]  # c_rr, c_rb, c_bb
    samples: int = 0

    def distance(self, ycc: np.ndarray) -> np.ndarray:
        """Mahalanobis distance of YCrCb pixels' chroma to this model."""
        m = np.asarray(self.mean, np.float32)
        a, b, c = self.cov
        det = a * c - b * b
        inv = np.array([[c, -b], [-b, a]], np.float32) / np.float32(det)
        d = ycc[:, 1:3].astype(np.float32) - m
        return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", d, inv, d), 0.0))


MIN_SD = 5.0  # no person's chroma is tighter than this (0-255 units): shading, noise and light give it
MIN_SAMPLES = 40


def fit_person(pixels_rgb: np.ndarray, min_llr: float = -1.0) -> PersonModel | None:
    """A person model from pixels known to be that person's skin (a face's middle, a hand): those the
    generic model does not rule out, trimmed to their central 80 % (eyes, lips, brows, hair dropped)."""
    if pixels_rgb.shape[0] < MIN_SAMPLES:
        return None
    ycc = ycrcb(pixels_rgb)
    ok = model_llr(pixels_rgb, ycc) > min_llr
    c = ycc[ok, 1:3].astype(np.float64)
    if c.shape[0] < MIN_SAMPLES:
        return None
    med = np.median(c, axis=0)
    d = np.linalg.norm(c - med, axis=1)
    c = c[d <= np.percentile(d, 80)]
    m = c.mean(axis=0)
    cov = np.cov(c.T) + np.eye(2) * MIN_SD**2
    return PersonModel((float(m[0]), float(m[1])), (float(cov[0, 0]), float(cov[0, 1]), float(cov[1, 1])),
                       int(c.shape[0]))


def person_mask(pixels_rgb: np.ndarray, people: list[PersonModel], max_distance: float,
                min_llr: float) -> np.ndarray:
    """Skin by the calibrated test: near one of the people's skin colour, and not ruled out by the
    generic model."""
    if pixels_rgb.shape[0] == 0 or not people:
        return np.zeros(pixels_rgb.shape[0], dtype=bool)
    ycc = ycrcb(pixels_rgb)
    near = np.zeros(pixels_rgb.shape[0], dtype=bool)
    for p in people:
        near |= p.distance(ycc) <= max_distance
    return near & (model_llr(pixels_rgb, ycc) > min_llr)

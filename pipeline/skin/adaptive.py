"""Automatic skin-threshold tuning: the ranges follow the tracked hand's colour, within hard limits.

Each frame the pixels of the tracked hand (depth-band pixels in its box, at its depth, whatever
their colour) are gated around the current ranges (so a sleeve or the background is not learnt),
their 3rd-97th percentiles become the target, and the ranges move towards it by ``rate``. Until a
hand's colour has been learnt, a vouched-for face (the /head joint or a head found from shape)
seeds the ranges every frame: one step from the face is not enough under a strong colour cast.
The hard limits in ``skin.adaptive.limits`` bound every range, so tuning can never drift onto the
background.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from pipeline.config import SkinConfig
from pipeline.skin.colour import FULL_SCALE, Ranges, channels, config_ranges, spaces_of

CHANNEL_NAMES = {"ycbcr": ("y", "cr", "cb"), "hsv": ("h", "s", "v"), "normrg": ("r", "g")}
MIN_PIXELS = 20


def percentiles(x: np.ndarray, ps: tuple[float, ...]) -> np.ndarray:
    """``np.percentile(x, ps, axis=0)`` (its default linear method), the same numbers to the bit,
    without its generic machinery: the few order statistics it needs by one partition, not a sort."""
    picks = _picks(x.shape[0], ps)
    kth = sorted({k for k, _ in picks} | {k + 1 for k, g in picks if g > 0})
    part = np.partition(x, kth, axis=0)
    out = []
    for k, g in picks:
        if g == 0.0:
            out.append(part[k])
            continue
        a, b = part[k], part[k + 1]
        d = b - a
        out.append(b - d * (1 - g) if g >= 0.5 else a + d * g)  # numpy's _lerp, both branches
    return np.stack(out)


def _picks(n: int, ps: tuple[float, ...]) -> list[tuple[int, float]]:
    """Per percentile of ``n`` values: (lower order statistic, fraction towards the next), as numpy's
    default linear method places them."""
    picks = []
    for p in ps:
        vi = (n - 1) * (p / 100.0)
        if vi >= n - 1:
            picks.append((n - 1, 0.0))
        elif vi < 0:
            picks.append((0, 0.0))
        else:
            k = int(np.floor(vi))
            picks.append((k, vi - k))
    return picks


def percentiles_u8(x: np.ndarray, ps: tuple[float, ...]) -> np.ndarray:
    """``percentiles`` of (M, C) uint8 columns, as float64, the same numbers to the bit: the order
    statistics by one partition of the bytes laid out channel by channel (a hand is a few thousand
    pixels: a third of the cost of partitioning them as interleaved float64)."""
    picks = _picks(x.shape[0], ps)
    kth = sorted({k for k, _ in picks} | {k + 1 for k, g in picks if g > 0})
    xt = np.ascontiguousarray(x.T)
    part = np.sort(xt, axis=1) if x.shape[0] <= 256 else np.partition(xt, kth, axis=1)  # sort: less set-up
    col = dict(zip(kth, part[:, kth].T.tolist(), strict=True))  # per order statistic, its value in each channel
    out = []
    for k, g in picks:
        if g == 0.0:
            out.append(col[k])
            continue
        # numpy's _lerp, both branches, in Python floats (IEEE doubles: the same numbers)
        out.append([(b - (b - a) * (1 - g)) if g >= 0.5 else (a + (b - a) * g)
                    for a, b in zip(col[k], col[k + 1], strict=True)])
    return np.array(out, dtype=np.float64)


class ThresholdTuner:
    """Holds the tuned ranges per colour space; ``ranges(cfg)`` gives what the branch should use."""

    def __init__(self) -> None:
        self._ranges: dict[str, Ranges] = {}
        self._limits: dict[str, tuple[list[float], list[float]]] = {}  # the hard limits (lo, hi) per channel
        self._key: Any = None
        self.hand_updates = 0  # updates learnt from the followed hand (a face only seeds until then)

    def _reset_if_changed(self, cfg: SkinConfig) -> None:
        key = (cfg.ycbcr, cfg.hsv, cfg.normrg, cfg.adaptive, cfg.color_space, cfg.combined)
        if key != self._key:  # the operator changed thresholds: start again from them
            self._key = key
            self._ranges = {sp: config_ranges(sp, cfg) for sp in spaces_of(cfg)}
            self._limits = {sp: tuple(r.tolist() for r in config_ranges(sp, getattr(cfg.adaptive.limits, sp)))
                            for sp in spaces_of(cfg)}
            self.hand_updates = 0

    def ranges(self, cfg: SkinConfig) -> dict[str, Ranges] | None:
        if not cfg.adaptive.enabled:
            return None
        self._reset_if_changed(cfg)
        return self._ranges

    def update(self, cfg: SkinConfig, pixels_rgb: np.ndarray, gate_scale: float = 1.0,
               pcts: tuple[float, float] = (3.0, 97.0), source: str = "hand") -> bool:
        """Move the ranges towards the colour of ``pixels_rgb`` (the hand's); True if they moved."""
        if not cfg.adaptive.enabled or pixels_rgb.shape[0] < MIN_PIXELS:
            return False
        self._reset_if_changed(cfg)
        ad = cfg.adaptive
        moved = False
        for sp in spaces_of(cfg):
            fs = FULL_SCALE[sp]
            n_ch = len(CHANNEL_NAMES[sp])
            raw = channels(pixels_rgb, sp)[:, :n_ch]
            lo, hi = self._ranges[sp]
            lim_lo, lim_hi = self._limits[sp]
            gate = ad.gate * fs * gate_scale
            # Three channels: the arithmetic in Python floats (IEEE doubles, as numpy's float64, the
            # same numbers to the bit) costs a tenth of a dozen numpy calls on 3-vectors.
            lo_l, hi_l = lo.tolist(), hi.tolist()
            g_lo = [x - gate for x in lo_l[:n_ch]]
            g_hi = [x + gate for x in hi_l[:n_ch]]
            if raw.dtype == np.uint8:
                # Byte channels: x >= a exactly when x >= ceil(a), x <= b when x <= floor(b).
                lo8, hi8 = [math.ceil(x) for x in g_lo], [math.floor(x) for x in g_hi]
                if any(a8 > 255 or b8 < 0 or a8 > b8 for a8, b8 in zip(lo8, hi8, strict=True)):
                    continue
                inside = cv2.inRange(np.ascontiguousarray(raw).reshape(1, -1, n_ch),
                                     np.array([max(x, 0) for x in lo8], np.float64),
                                     np.array([min(x, 255) for x in hi8], np.float64)).reshape(-1) > 0
                sel = raw[inside]
                if sel.shape[0] < MIN_PIXELS:
                    continue
                t_lo, t_hi = percentiles_u8(sel, pcts).tolist()
            else:
                ch = raw.astype(np.float64)
                ok = np.all((ch >= np.array(g_lo)) & (ch <= np.array(g_hi)), axis=1)
                if ok.sum() < MIN_PIXELS:
                    continue
                t_lo, t_hi = percentiles(ch[ok], pcts).tolist()
            new_lo, new_hi = list(lo_l), list(hi_l)
            for i in range(n_ch):
                tl, th = t_lo[i] - 0.02 * fs, t_hi[i] + 0.02 * fs
                half = max((th - tl) / 2, ad.min_width * fs / 2)
                mid = (tl + th) / 2
                # np.clip is minimum(maximum(x, low), high)
                new_lo[i] = min(max((1 - ad.rate) * lo_l[i] + ad.rate * (mid - half), lim_lo[i]), lim_hi[i])
                new_hi[i] = min(max((1 - ad.rate) * hi_l[i] + ad.rate * (mid + half), lim_lo[i]), lim_hi[i])
            self._ranges[sp] = (np.array(new_lo), np.maximum(np.array(new_hi), np.array(new_lo)))
            moved = True
        if moved and source == "hand":
            self.hand_updates += 1
        return moved

    def current(self) -> dict[str, Ranges]:
        """The tuned ranges as they are now (a copy, for readers in other threads)."""
        return dict(self._ranges)

    def snapshot(self) -> dict[str, Any]:
        """The tuned ranges, per space and channel (for /api/health)."""
        out: dict[str, Any] = {}
        for sp, (lo, hi) in self._ranges.items():
            out[sp] = {name: [round(float(lo[i]), 3), round(float(hi[i]), 3)]
                       for i, name in enumerate(CHANNEL_NAMES[sp])}
        return out

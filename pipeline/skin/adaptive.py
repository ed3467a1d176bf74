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
    part = np.partition(np.ascontiguousarray(x.T), kth, axis=1)
    col = {k: part[:, k].astype(np.float64) for k in kth}
    out = []
    for k, g in picks:
        if g == 0.0:
            out.append(col[k])
            continue
        a, b = col[k], col[k + 1]
        d = b - a
        out.append(b - d * (1 - g) if g >= 0.5 else a + d * g)  # numpy's _lerp, both branches
    return np.stack(out)


class ThresholdTuner:
    """Holds the tuned ranges per colour space; ``ranges(cfg)`` gives what the branch should use."""

    def __init__(self) -> None:
        self._ranges: dict[str, Ranges] = {}
        self._limits: dict[str, Ranges] = {}  # the hard limits, with the ranges they bound
        self._key: Any = None
        self.hand_updates = 0  # updates learnt from the followed hand (a face only seeds until then)

    def _reset_if_changed(self, cfg: SkinConfig) -> None:
        key = (cfg.ycbcr, cfg.hsv, cfg.normrg, cfg.adaptive, cfg.color_space, cfg.combined)
        if key != self._key:  # the operator changed thresholds: start again from them
            self._key = key
            self._ranges = {sp: config_ranges(sp, cfg) for sp in spaces_of(cfg)}
            self._limits = {sp: config_ranges(sp, getattr(cfg.adaptive.limits, sp)) for sp in spaces_of(cfg)}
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
            g_lo, g_hi = lo[:n_ch] - gate, hi[:n_ch] + gate
            if raw.dtype == np.uint8:
                # Byte channels: x >= a exactly when x >= ceil(a), x <= b when x <= floor(b).
                lo8, hi8 = np.ceil(g_lo), np.floor(g_hi)
                if (lo8 > 255).any() or (hi8 < 0).any() or (lo8 > hi8).any():
                    continue
                inside = cv2.inRange(np.ascontiguousarray(raw).reshape(1, -1, n_ch), lo8.clip(0, 255),
                                     hi8.clip(0, 255)).reshape(-1) > 0
                sel = raw[inside]
                if sel.shape[0] < MIN_PIXELS:
                    continue
                t_lo, t_hi = percentiles_u8(sel, pcts)
            else:
                ch = raw.astype(np.float64)
                ok = np.all((ch >= g_lo) & (ch <= g_hi), axis=1)
                if ok.sum() < MIN_PIXELS:
                    continue
                t_lo, t_hi = percentiles(ch[ok], pcts)
            t_lo, t_hi = t_lo - 0.02 * fs, t_hi + 0.02 * fs
            half = np.maximum((t_hi - t_lo) / 2, ad.min_width * fs / 2)
            mid = (t_lo + t_hi) / 2
            new_lo, new_hi = lo.copy(), hi.copy()
            new_lo[:n_ch] = (1 - ad.rate) * lo[:n_ch] + ad.rate * (mid - half)
            new_hi[:n_ch] = (1 - ad.rate) * hi[:n_ch] + ad.rate * (mid + half)
            new_lo[:n_ch] = np.clip(new_lo[:n_ch], lim_lo[:n_ch], lim_hi[:n_ch])
            new_hi[:n_ch] = np.clip(new_hi[:n_ch], lim_lo[:n_ch], lim_hi[:n_ch])
            self._ranges[sp] = (new_lo, np.maximum(new_hi, new_lo))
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

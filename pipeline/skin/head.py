"""Heads found from depth and shape, and kept as tracks: face removal without /head or a detector.

A face is a head-sized skin blob on top of a person's silhouette. Around a skin candidate, the
depth image is cut into the layer of surfaces at the candidate's depth (``face.head.layer_m``);
row by row, the silhouette's width through the candidate's centre is measured:

- at the candidate's centre it is a face's width (``min_width_m`` - ``max_width_m``; the lower
  quartile of its rows within 4 cm: a hand beside the face widens the rows it touches);
- above it the silhouette ends within a head's height (hair, then nothing at that depth);
- below it, a head's height down, it is at least ``shoulders_ratio`` times wider (the shoulders).

A hand held up beside the face is narrower than a face or joined to the face's width; a hand in front
of the face is a different layer with a forearm, not shoulders, below; a hand on the chest is as wide
as the torso. The image's up is taken as the world's up (a camera rolled by a few degrees at most).
Found heads, the skeleton's ``/head`` and detector faces all update ``HeadTracks``; every track is
removed from the skin points for ``face.head_max_age_s`` after it was last seen.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.config import HeadFinderConfig
from pipeline.geometry import dist, median
from pipeline.messages import Vec3

SAME_HEAD_M = 0.25
STILL_FACE_M = 0.05  # a face's skin centroid moves less than this while the head holds still (noise, breathing)
MIN_SHOULDERS_M = 0.22  # the narrowest shoulders (a small adult, seen from above or leaning)


def chroma(rgb: np.ndarray) -> np.ndarray:
    """The median chromaticity (r, g: each channel's share of R + G + B) of (N, 3) RGB pixels: the
    colour without its brightness, so that shading and the light's strength leave it alone."""
    c = rgb.astype(np.float32)
    s = c.sum(axis=1) + np.float32(1.0)
    return median(c[:, :2] / s[:, None]).astype(np.float64)


@dataclass
class HeadShape:
    face_w_m: float
    top_m: float  # how far the silhouette goes on above the blob's top
    shoulders_w_m: float | None  # None: below the image
    head: bool


def _runs_through(mask: np.ndarray, col: int) -> np.ndarray:
    """Per row, the length of the run of True through column ``col`` (0 where it is False)."""
    left = mask[:, : col + 1][:, ::-1]
    right = mask[:, col:]
    nl = np.where(left.all(axis=1), left.shape[1], np.argmin(left, axis=1))
    nr = np.where(right.all(axis=1), right.shape[1], np.argmin(right, axis=1))
    return np.where(mask[:, col], nl + nr - 1, 0)


def head_shape(depth_mm: np.ndarray, K: np.ndarray, centre_m: np.ndarray, top_px: int, surface_z_m: float,
               cfg: HeadFinderConfig) -> HeadShape:
    """Measure the silhouette around a candidate whose surface centre is ``centre_m`` (camera frame)
    and whose topmost pixel row is ``top_px``."""
    h, w = depth_mm.shape
    z = float(surface_z_m)
    ppm = K[0, 0] / max(z, 0.3)  # pixels per metre at the candidate
    uc = K[0, 0] * centre_m[0] / centre_m[2] + K[0, 2]
    vc = K[1, 1] * centre_m[1] / centre_m[2] + K[1, 2]
    step = max(1, round(0.01 * ppm))  # a 1 cm grid
    v0 = max(int(top_px - 0.35 * ppm), 0)
    v1 = min(int(vc + 0.45 * ppm), h - 1)
    u0, u1 = max(int(uc - 0.4 * ppm), 0), min(int(uc + 0.4 * ppm), w - 1)
    rows = np.arange(v0, v1 + 1, step)
    cols = np.arange(u0, u1 + 1, step)
    if rows.size < 3 or cols.size < 3:
        return HeadShape(0.0, 0.0, None, False)
    sub = depth_mm[np.ix_(rows, cols)].astype(np.float32) * np.float32(0.001)
    layer = ((sub > 0) & (np.abs(sub - np.float32(z)) < np.float32(cfg.layer_m))).astype(np.uint8)
    # Close one-cell holes (depth dropouts, shadow pixels) so that they do not cut a row in two.
    layer = cv2.morphologyEx(layer, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)).astype(bool)
    c0 = int(np.clip(round((uc - u0) / step), 0, cols.size - 1))
    width_m = _runs_through(layer, c0) * step / ppm
    off_m = (rows - vc) / ppm  # metres below the centre (image down)
    # The face's width where nothing touches it: a hand or an object beside the face at its depth
    # widens the rows it touches and never narrows one, so a low quantile of the face's rows (not
    # their median) is its own width; not the narrowest, which a single dropout row would decide.
    face = width_m[np.abs(off_m) <= 0.04]
    face_w = float(np.sort(face)[(face.size - 1) // 4]) if face.size else 0.0
    # Upwards from the blob's top, along the centre column: how far does the same surface go on?
    col = layer[:, c0]
    k = int(np.searchsorted(rows, top_px))
    run = 0
    for r in range(min(k, col.size) - 1, -1, -1):  # rows above the top, nearest first (at most ~35)
        if not col[r]:
            break
        run += 1
    top_m = run * step / ppm
    below = (off_m >= 0.16) & (off_m <= 0.40)
    # Shoulders below the image cannot be seen, and without them nothing is called a head.
    shoulders = float(width_m[below].max()) if below.sum() >= 3 and vc + 0.3 * ppm < h else None
    ok = (cfg.min_width_m <= face_w <= cfg.max_width_m and top_m <= 0.15 and shoulders is not None
          and shoulders >= max(cfg.shoulders_ratio * face_w, MIN_SHOULDERS_M))
    return HeadShape(face_w, top_m, shoulders, bool(ok))


@dataclass
class HeadTrack:
    position_m: np.ndarray
    stamp_s: float
    hits: int = 1
    source: str = "shape"
    # Where this head's face skin was (the centroid of the skin within the removal radius) when the
    # skeleton or the detector last placed it: while the same skin stays there, the head is still there.
    # None: placed, its face not measured yet.
    face_m: np.ndarray | None = None
    looked: bool = False  # was it inside a region searched this frame
    # The depth span of this person's upper body relative to the head (nearest, farthest), measured
    # while a healthy skeleton placed it: the body does not vanish with the skeleton.
    body_dz: tuple[float, float] | None = None
    # The chromaticity of this head's face skin (``chroma``), measured whenever a search held it.
    face_rg: np.ndarray | None = None


class HeadTracks:
    """Every head seen lately (skeleton, detector, depth shape), each kept ``max_age_s``.

    A head found by shape alone keeps its own track: it never moves one the skeleton or the detector
    placed (a head-shaped patch of shirt below the face must not drag the face's track onto the chest).
    A placed head's age counts only while it is looked at: in frames whose search regions leave it
    out nothing is known of it. Looked at, it is renewed while the face's own skin stays where it was
    when last placed (within ``STILL_FACE_M``): a face that holds still after the skeleton is lost stays
    a face; one that moved, or skin that changed there (a hand coming to the face), ages as before."""

    def __init__(self) -> None:
        self.tracks: list[HeadTrack] = []
        self._last_stamp: float | None = None

    def reset(self) -> None:
        self.tracks = []
        self._last_stamp = None

    def update(self, position_m: Vec3 | np.ndarray, stamp_s: float, source: str) -> None:
        p = np.asarray(position_m, dtype=np.float64)
        best = None
        for tr in self.tracks:
            if source == "shape" and tr.source != "shape":
                continue
            d = dist(tr.position_m, p)
            if d < SAME_HEAD_M and (best is None or d < dist(best.position_m, p)):
                best = tr
        if best is None:
            best = HeadTrack(p, stamp_s, 1, source)
            self.tracks.append(best)
        else:
            best.position_m, best.stamp_s, best.hits = p, stamp_s, best.hits + 1
        if source != "shape":
            best.source, best.face_m = source, None  # placed: its face is measured afresh

    def remember_body(self, head_m: np.ndarray, dz: tuple[float, float]) -> None:
        """The skeleton's upper body spans ``dz`` in depth about its head ``head_m``: keep it with that
        head's track, for the frames after the skeleton is lost."""
        for tr in self.tracks:
            if tr.source != "shape" and dist(tr.position_m, head_m) < SAME_HEAD_M:
                tr.body_dz = dz

    def observe(self, stamp_s: float, pts: np.ndarray, radius_m: float, min_points: int,
                inside: Callable[[np.ndarray, float], bool], colours: np.ndarray | None = None) -> None:
        """One search's skin points (before any removal): measure the face of each head placed this
        frame, renew each placed earlier whose face skin is still where it was. ``inside(p, r)``: does
        the searched region hold the sphere of radius ``r`` around ``p``; fewer than ``min_points``
        skin points near a head say nothing about its face. ``colours``: the points' RGB, for the
        face's chromaticity."""
        for tr in self.tracks:
            if not inside(tr.position_m, radius_m):
                continue
            d = pts - tr.position_m
            at = np.einsum("ij,ij->i", d, d) < radius_m * radius_m
            if colours is not None and np.count_nonzero(at) >= min_points:
                tr.face_rg = chroma(colours[at])
            if tr.source == "shape":
                continue
            tr.looked = True
            near = pts[at]
            if near.shape[0] < min_points:
                continue
            c = near.mean(axis=0).astype(np.float64)
            if tr.face_m is None:
                tr.face_m = c
            elif dist(c, tr.face_m) < STILL_FACE_M:
                tr.stamp_s = stamp_s

    def end_frame(self, stamp_s: float) -> None:
        """A placed head no search looked at this frame does not age (its clock is held)."""
        if self._last_stamp is not None:
            dt = stamp_s - self._last_stamp
            for tr in self.tracks:
                if tr.source != "shape" and not tr.looked and tr.stamp_s < stamp_s:
                    tr.stamp_s += dt
        for tr in self.tracks:
            tr.looked = False
        self._last_stamp = stamp_s

    def current(self, stamp_s: float, max_age_s: float) -> list[HeadTrack]:
        """Heads to remove: every one seen within ``max_age_s``; one found by shape alone only once
        seen twice (a single look-alike frame removes nothing)."""
        self.tracks = [t for t in self.tracks if abs(stamp_s - t.stamp_s) <= max_age_s]
        return [t for t in self.tracks if t.source != "shape" or t.hits >= 2]

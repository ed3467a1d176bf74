"""The Haar-cascade face detector node: OpenCV's frontal-face cascade, at its own lower rate.

It runs on a region around the /head joint when the skeleton has one (the last face it saw
otherwise, else the whole frame at half resolution), on every ``face.detector.every_n_frames``-th
frame, off the event loop. Its boxes (and their 3D centres) let the skin branch remove face
clusters even when the skeleton is lost. It never slows the main path: the skin branch reads its
latest output and does not wait for it (except offline, where results must be deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import Frame, Joints, Vec3, vec3

HEAD = JOINT_NAMES.index("head")
CASCADE = "haarcascade_frontalface_default.xml"


@dataclass(frozen=True)
class FaceBoxes:
    """Faces found in frame ``seq``: pixel boxes (u0, v0, u1, v1) and their 3D centres (or None)."""

    seq: int
    stamp_s: float
    boxes_px: tuple[tuple[int, int, int, int], ...]
    centres_m: tuple[Vec3 | None, ...]


def due(cfg: Config, seq: int) -> bool:
    return cfg.face.detector.enabled and seq % cfg.face.detector.every_n_frames == 0


def last_due(seq: int, cfg: Config) -> int:
    """The latest frame at or before ``seq`` that the detector processes (offline lockstep)."""
    if not cfg.face.detector.enabled:
        return -1
    return seq - seq % cfg.face.detector.every_n_frames


class FaceDetectorNode:
    """Consumes a ``Frame`` and the latest ``Joints``; produces ``FaceBoxes`` on due frames."""

    name = "face_detector"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self._cascade: cv2.CascadeClassifier | None = None
        self._last_centre: np.ndarray | None = None

    def wants(self, cfg: Config, frame: Frame) -> bool:
        """Checked on the event loop before dispatch: only due frames reach ``process``."""
        return due(cfg, frame.seq)

    def open(self) -> None:
        path = cv2.data.haarcascades + CASCADE  # type: ignore[attr-defined]
        cascade = cv2.CascadeClassifier(path)
        if cascade.empty():
            raise RuntimeError(f"cannot load OpenCV's face cascade {path}")
        self._cascade = cascade

    def close(self) -> None:
        self._cascade = None

    def _region(self, frame: Frame, head: np.ndarray | None) -> tuple[int, int, int, int, float]:
        """(u0, v0, u1, v1, scale) of the image part to search."""
        h, w = frame.shape
        if head is not None and head[2] > 0.3:
            half = frame.K[0, 0] * 0.3 / head[2]
            u = frame.K[0, 0] * head[0] / head[2] + frame.K[0, 2]
            v = frame.K[1, 1] * head[1] / head[2] + frame.K[1, 2]
            u0, u1 = max(int(u - half), 0), min(int(u + half), w)
            v0, v1 = max(int(v - half), 0), min(int(v + half), h)
            if u1 - u0 > 24 and v1 - v0 > 24:
                return u0, v0, u1, v1, 1.0
        return 0, 0, w, h, (0.5 if w > 400 else 1.0)

    def process(self, cfg: Config, frame: Frame, joints: Joints | None = None) -> FaceBoxes | None:
        if not due(cfg, frame.seq):
            return None
        assert self._cascade is not None, "open() first"
        dc = cfg.face.detector
        head = None
        if joints is not None and abs(joints.stamp_s - frame.stamp_s) <= cfg.face.head_max_age_s:
            hv = joints.get(HEAD)
            head = None if hv is None else np.asarray(hv)
        if head is None:
            head = self._last_centre
        u0, v0, u1, v1, scale = self._region(frame, head)
        gray = cv2.cvtColor(np.ascontiguousarray(frame.rgb[v0:v1, u0:u1]), cv2.COLOR_RGB2GRAY)
        if scale != 1.0:
            gray = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        gray = cv2.equalizeHist(gray)
        far = float(head[2]) + 0.5 if head is not None else cfg.skin.depth.far_m
        min_px = max(int(frame.K[0, 0] * dc.min_face_m / max(far, 0.5) * scale), 12)
        found = self._cascade.detectMultiScale(gray, scaleFactor=dc.scale_factor, minNeighbors=dc.min_neighbors,
                                               minSize=(min_px, min_px))
        boxes, centres = [], []
        for x, y, bw, bh in (found if len(found) else []):
            bu0, bv0 = int(u0 + x / scale), int(v0 + y / scale)
            bu1, bv1 = int(u0 + (x + bw) / scale), int(v0 + (y + bh) / scale)
            boxes.append((bu0, bv0, bu1, bv1))
            centres.append(self._centre(frame, bu0, bv0, bu1, bv1))
        known = [c for c in centres if c is not None]
        if known:
            self._last_centre = np.asarray(known[0])
        return FaceBoxes(frame.seq, frame.stamp_s, tuple(boxes), tuple(centres))

    @staticmethod
    def _centre(frame: Frame, u0: int, v0: int, u1: int, v1: int) -> Vec3 | None:
        """3D centre of a face box: median depth of its middle, back-projected, plus half a head."""
        du, dv = (u1 - u0) // 4, (v1 - v0) // 4
        patch = frame.depth_mm[v0 + dv:v1 - dv, u0 + du:u1 - du]
        valid = patch[patch > 0]
        if valid.size < 5:
            return None
        z = float(np.median(valid)) / 1000.0 + 0.08  # face surface -> head centre
        u, v = (u0 + u1) / 2, (v0 + v1) / 2
        return vec3(np.array([(u - frame.K[0, 2]) * z / frame.K[0, 0], (v - frame.K[1, 2]) * z / frame.K[1, 1], z]))

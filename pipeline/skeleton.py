"""The skeleton branch: the body tracker's 15 joints, as openni_tracker would publish them."""

from __future__ import annotations

import numpy as np

from pipeline.config import Config
from pipeline.messages import Frame, Joints


class SkeletonNode:
    """Consumes a ``Frame``; produces ``Joints`` (15,3) metres in the camera frame, NaN where the
    tracker has no joint. A frame without any body tracker data gives all-NaN joints, so the
    selector still sees one skeleton message per frame. Cheap: runs on the event loop."""

    name = "skeleton"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, frame: Frame) -> Joints:
        if frame.skeleton_m is None:
            pos = np.full((15, 3), np.nan)
        else:
            pos = np.asarray(frame.skeleton_m, dtype=np.float64)
            if pos.shape != (15, 3):
                raise ValueError(f"skeleton must be (15,3), got {pos.shape}")
        self.waiting_reason = None if np.isfinite(pos).all(axis=1).any() else "no person tracked"
        return Joints(frame.seq, frame.stamp_s, pos)

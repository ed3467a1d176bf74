"""Replay of a ``.npz`` recording: at the recorded rate, or as fast as possible (offline)."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pipeline.messages import Frame
from pipeline.recording import Recording, load_recording


class ReplaySource:
    """Frames of a recording in order. Live (``realtime``) replay is paced at the recorded rate and
    stamped with wall time, so looping never sends time backwards; offline replay keeps the
    recorded stamps and sequence numbers. At the end: loop, or ``None`` (end of stream)."""

    name = "capture"
    blocking = False  # frames come from memory: read on the event loop, no thread hop

    def __init__(self, recording: Recording | str | Path, *, realtime: bool = True, loop: bool = False,
                 speed: float = 1.0):
        self._recording = recording if isinstance(recording, Recording) else None
        self._path = None if isinstance(recording, Recording) else Path(recording)
        self.realtime = realtime
        self.loop = loop
        self.speed = speed
        self._i = 0
        self._seq = 0
        self._period: float | None = None

    @property
    def recording(self) -> Recording:
        if self._recording is None:
            raise RuntimeError("open() first")
        return self._recording

    def open(self) -> None:
        if self._recording is None:
            assert self._path is not None
            self._recording = self._load(self._path)

    def _load(self, path: Path) -> Recording:
        return load_recording(path)

    def close(self) -> None:
        pass

    def period_s(self) -> float | None:
        if not self.realtime:
            return None
        if self._period is None:  # once: asked before every frame
            d = np.diff(self.recording.stamp)
            med = float(np.median(d)) if d.size else 0.0
            self._period = med if med > 0 else 1.0 / 30.0
        return self._period / self.speed

    def read(self) -> Frame | None:
        rec = self.recording
        if self._i >= len(rec):
            if not self.loop:
                return None
            self._i = 0
        i = self._i
        self._i += 1
        seq = self._seq
        self._seq += 1
        if self.realtime:
            return rec.frame(i, seq=seq, stamp_s=time.time())
        return rec.frame(i, seq=seq)

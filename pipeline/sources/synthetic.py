"""The synthetic source: a scenario of ``scenes`` rendered live, or written as a recording."""

from __future__ import annotations

import time
from collections.abc import Callable

from pipeline.messages import Frame
from pipeline.recording import Recording
from pipeline.sources.scenes import SCENARIOS, SyntheticScene

__all__ = ["SCENARIOS", "SyntheticScene", "SyntheticSource", "synth_recording"]


class SyntheticSource:
    """Live source over a synthetic scene: frames at the configured rate, stamped with wall time.
    ``seq`` is the frame index, so frame ``seq`` of the same scene is its ground truth."""

    name = "capture"

    def __init__(self, scenario: str = "handover", resolution: str = "vga", seed: int = 0, fps: float = 30.0,
                 robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49)):
        if scenario not in SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}")
        self._args = (scenario, resolution, seed, fps, robot_c)
        self.fps = fps
        self.scene: SyntheticScene | None = None
        self._index = 0

    def open(self) -> None:
        if self.scene is None:
            self.scene = SyntheticScene(*self._args)

    def close(self) -> None:
        pass  # the scene is kept: re-opening after a failure resumes where it was

    def period_s(self) -> float | None:
        return 1.0 / self.fps

    def read(self) -> Frame:
        assert self.scene is not None, "open() first"
        frame = self.scene.render(self._index, stamp_s=time.time())
        self._index += 1
        return frame


def synth_recording(scenario: str = "handover", frames: int = 150, seed: int = 0, resolution: str = "vga",
                    fps: float = 30.0, robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49),
                    progress: Callable[[int, int], None] | None = None) -> Recording:
    """Render ``frames`` frames of a scenario into a ``Recording`` (stamps from 0 at ``fps``)."""
    if frames < 1:
        raise ValueError("frames must be at least 1")
    scene = SyntheticScene(scenario, resolution, seed, fps, robot_c)
    out = []
    for i in range(frames):
        out.append(scene.render(i))
        if progress is not None:
            progress(i + 1, frames)
    return Recording.from_frames(out)

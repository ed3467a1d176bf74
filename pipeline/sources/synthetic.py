"""The synthetic source: a scenario of ``scenes`` rendered live, or written as a recording."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

from pipeline.messages import Frame
from pipeline.recording import Recording
from pipeline.sources.scenes import ALL_SCENARIOS, SCENARIOS, SyntheticScene
from pipeline.sources.worker import RenderWorker

__all__ = ["SCENARIOS", "SyntheticScene", "SyntheticSource", "synth_recording"]


class SyntheticSource:
    """Live source over a synthetic scene: frames at the configured rate, stamped with wall time.
    ``seq`` is the frame index, so frame ``seq`` of the same scene is its ground truth.

    With ``process=True`` (the server's choice) frames are rendered ahead in a worker process, as
    a camera driver would deliver them, so rendering never competes with the pipeline for the GIL.
    """

    name = "capture"

    def __init__(self, scenario: str = "handover", resolution: str = "vga", seed: int = 0, fps: float = 30.0,
                 robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49), process: bool = False,
                 view: tuple[tuple[float, float, float], tuple[float, float, float, float]] | None = None,
                 wall_clock: bool = False):
        """``view`` and ``wall_clock``: one world shared by several servers (``source.shared_world``):
        the camera at ``view`` in it, frame i taken at Unix time i / fps and stamped so (needs
        ``process``)."""
        if scenario not in ALL_SCENARIOS:
            raise ValueError(f"unknown scenario {scenario!r}")
        if wall_clock and not process:
            raise ValueError("a wall-clock synthetic source renders in a worker process (process=True)")
        self._args = (scenario, resolution, seed, fps, robot_c, view)
        self.fps = fps
        self.process = process
        self.wall_clock = wall_clock
        self.scene: SyntheticScene | None = None
        self._worker: RenderWorker | None = None
        self._index = 0

    def open(self) -> None:
        if self.process:
            if self._worker is None:
                self._worker = RenderWorker(self._args, self.wall_clock)
        elif self.scene is None:
            self.scene = SyntheticScene(*self._args)

    def close(self) -> None:
        # An in-process scene is kept (re-opening resumes where it was); a worker is stopped.
        if self._worker is not None:
            self._worker.close()
            self._worker = None

    def period_s(self) -> float | None:
        return None if self.wall_clock else 1.0 / self.fps  # wall clock: the worker keeps the time

    def read(self) -> Frame:
        if self._worker is not None:
            frame = self._worker.next()
        else:
            assert self.scene is not None, "open() first"
            frame = self.scene.render(self._index)
        self._index += 1
        if self.wall_clock:
            return frame  # stamped with the moment it shows, the same in every server of the world
        # Stamped on delivery, like a camera frame at the moment it reaches the host.
        return dataclasses.replace(frame, stamp_s=time.time())


def synth_recording(scenario: str = "handover", frames: int = 150, seed: int = 0, resolution: str = "vga",
                    fps: float = 30.0, robot_c: tuple[float, float, float] = (0.5, 0.46, 0.49),
                    progress: Callable[[int, int], None] | None = None,
                    view: tuple[tuple[float, float, float], tuple[float, float, float, float]] | None = None
                    ) -> Recording:
    """Render ``frames`` frames of a scenario into a ``Recording`` (stamps from 0 at ``fps``);
    ``view``: from this camera pose in a world shared with other cameras (see ``SyntheticScene``)."""
    if frames < 1:
        raise ValueError("frames must be at least 1")
    scene = SyntheticScene(scenario, resolution, seed, fps, robot_c, view)
    out = []
    for i in range(frames):
        out.append(scene.render(i))
        if progress is not None:
            progress(i + 1, frames)
    return Recording.from_frames(out)

"""The ``rosbag`` source: a ROS 1/ROS 2/MCAP bag replayed like a recording."""

from __future__ import annotations

from pathlib import Path

from pipeline.config import Config
from pipeline.recording import Recording
from pipeline.sources.replay import ReplaySource


class RosbagSource(ReplaySource):
    """Reads the whole bag on open (``rosbag.load_bag``), then replays it frame by frame."""

    def __init__(self, path: str | Path, cfg: Config, *, realtime: bool = True, loop: bool = False,
                 speed: float = 1.0):
        super().__init__(path, realtime=realtime, loop=loop, speed=speed)
        self._cfg = cfg

    def _load(self, path: Path) -> Recording:
        from pipeline.sources.rosbag import load_bag

        return load_bag(path, self._cfg)

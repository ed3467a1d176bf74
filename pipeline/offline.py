"""Offline tracking: the live graph in lockstep over a recording, one message per frame."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.bus import Bus
from pipeline.config import Config
from pipeline.graph import build_graph
from pipeline.publish import output_frame, waiting_message
from pipeline.recording import Recording, load_recording
from pipeline.sources.replay import ReplaySource


@dataclass
class OfflineRun:
    """Per topic, the message of each frame (None where none came); time per frame; counts."""

    messages: dict[str, list[dict[str, Any] | None]]
    frame_times_s: list[float]
    selected: dict[str, int]


async def run_offline(recording: Recording, config: Config, topics: Sequence[str] = ("/hand_followed",),
                      progress: Callable[[int, int], None] | None = None, mcap: str | None = None) -> OfflineRun:
    """Run every frame of ``recording`` through the graph in lockstep; collect ``topics``; with
    ``mcap``, also write the Foxglove channels of every frame there."""
    bus = Bus()
    sub = bus.subscribe(frozenset(topics), maxsize=None)
    graph = build_graph(config, source=ReplaySource(recording, realtime=False, loop=False), bus=bus,
                        lockstep=True, mcap=mcap)
    n = len(recording)
    by_topic: dict[str, dict[int, dict[str, Any]]] = {t: {} for t in topics}

    def drain() -> None:
        while (text := sub.get_nowait()) is not None:
            msg = json.loads(text)
            by_topic[msg["topic"]].setdefault(msg["seq"], msg)

    async with graph:
        # The source emits a frame only after the previous one was published (or failed), so at
        # the end of the stream every frame's message is already queued.
        eos = asyncio.ensure_future(graph.end_of_stream.wait())
        while not eos.done():
            await asyncio.wait({eos}, timeout=0.25)
            drain()
            if progress is not None:
                progress(len(by_topic[topics[0]]), n)
    drain()
    return OfflineRun({t: [by_topic[t].get(i) for i in range(n)] for t in topics}, list(graph.frame_times_s),
                      dict(graph.selector.selected))


async def track_async(recording: Recording, config: Config,
                      progress: Callable[[int, int], None] | None = None,
                      mcap: str | None = None) -> list[dict[str, Any]]:
    """One ``/hand_followed`` message per frame of ``recording``.

    A frame that no message came out for (a node failed on it) gets a message with state
    ``waiting`` and the reason, so the output always has exactly one line per input frame.
    """
    run = await run_offline(recording, config, ("/hand_followed",), progress, mcap)
    fid = output_frame(config).frame_id
    return [m or waiting_message(i, float(recording.stamp[i]), fid, "frame not processed (a node failed on it)")
            for i, m in enumerate(run.messages["/hand_followed"])]


def track(path: str | Path, out: str | Path, config: Config,
          progress: Callable[[int, int], None] | None = None, mcap: str | Path | None = None) -> int:
    """``handtrack track``: write one JSON line per frame of the recording at ``path`` (and, with
    ``mcap``, the Foxglove channels of every frame)."""
    rec = load_recording(path)
    msgs = asyncio.run(track_async(rec, config, progress, None if mcap is None else str(mcap)))
    with open(out, "w", encoding="utf-8") as fh:
        for m in msgs:
            fh.write(json.dumps(m, separators=(",", ":")) + "\n")
    return len(msgs)

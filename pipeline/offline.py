"""Offline tracking: the live graph in lockstep over a recording, one message per frame."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pipeline.bus import Bus
from pipeline.config import Config
from pipeline.graph import build_graph
from pipeline.publish import message
from pipeline.recording import Recording, load_recording
from pipeline.sources.replay import ReplaySource


async def track_async(recording: Recording, config: Config,
                      progress: Callable[[int, int], None] | None = None) -> list[dict[str, Any]]:
    """Run every frame of ``recording`` through the graph; one ``/hand_followed`` message each.

    A frame that no message came out for (a node failed on it) gets a message with state
    ``waiting`` and the reason, so the output always has exactly one line per input frame.
    """
    bus = Bus()
    sub = bus.subscribe(frozenset({"/hand_followed"}), maxsize=None)
    graph = build_graph(config, source=ReplaySource(recording, realtime=False, loop=False), bus=bus,
                        lockstep=True)
    n = len(recording)
    by_seq: dict[int, dict[str, Any]] = {}
    def drain() -> None:
        while (text := sub.get_nowait()) is not None:
            msg = json.loads(text)
            by_seq.setdefault(msg["seq"], msg)

    async with graph:
        # The source emits a frame only after the previous one was published (or failed), so at
        # the end of the stream every frame's message is already queued.
        eos = asyncio.ensure_future(graph.end_of_stream.wait())
        while not eos.done():
            await asyncio.wait({eos}, timeout=0.25)
            drain()
            if progress is not None:
                progress(len(by_seq), n)
    drain()
    fid = config.camera.frame_id
    out = []
    for i in range(n):
        out.append(by_seq.get(i) or message("/hand_followed", i, float(recording.stamp[i]), fid, None, None,
                                            "waiting", "frame not processed (a node failed on it)"))
    return out


def track(path: str | Path, out: str | Path, config: Config,
          progress: Callable[[int, int], None] | None = None) -> int:
    """``handtrack track``: write one JSON line per frame of the recording at ``path``."""
    rec = load_recording(path)
    msgs = asyncio.run(track_async(rec, config, progress))
    with open(out, "w", encoding="utf-8") as fh:
        for m in msgs:
            fh.write(json.dumps(m, separators=(",", ":")) + "\n")
    return len(msgs)

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass

import pytest

from pipeline.bus import Bus
from pipeline.config import Config
from pipeline.engine import Graph, MapStage, NodeStats, Slot, SourceStage


@dataclass(frozen=True)
class Item:
    seq: int


class ListSource:
    """A real source over a list: the engine's contract, no mocks."""

    name = "capture"

    def __init__(self, n: int, period_s: float | None = None):
        self.items = [Item(i) for i in range(n)]
        self._period = period_s
        self.i = 0

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def period_s(self) -> float | None:
        return self._period

    def read(self) -> Item | None:
        if self.i >= len(self.items):
            return None
        self.i += 1
        return self.items[self.i - 1]


class Collect:
    waiting_reason = None

    def __init__(self, name: str, delay_s: float = 0.0, fail_on: set[int] | None = None):
        self.name = name
        self.delay_s = delay_s
        self.fail_on = fail_on or set()
        self.seen: list[int] = []
        self.threads: set[str] = set()
        self.opened = 0

    def open(self) -> None:
        self.opened += 1

    def close(self) -> None:
        pass

    def process(self, cfg: object, item: Item) -> Item:
        self.threads.add(threading.current_thread().name)
        if item.seq in self.fail_on:
            self.fail_on.discard(item.seq)
            raise ValueError(f"bad item {item.seq}")
        if self.delay_s:
            time.sleep(self.delay_s)
        self.seen.append(item.seq)
        return item


async def test_slot_keeps_latest_and_a_late_reader_skips() -> None:
    slot: Slot[int] = Slot("s")
    for v in range(5):
        slot.put(v)
    version, value = await slot.next(0)
    assert (version, value) == (5, 4)
    waiter = asyncio.create_task(slot.next(5))
    await asyncio.sleep(0)
    assert not waiter.done()
    slot.put(9)
    assert await waiter == (6, 9)


async def test_slow_consumer_skips_and_never_slows_the_source() -> None:
    src = ListSource(40, period_s=0.005)
    g = Graph(Config(), Bus())
    frames, out = g.slot("frames"), g.slot("out")
    g.add(SourceStage(src, g, frames))
    slow = Collect("slow", delay_s=0.03)
    stage = MapStage(slow, g, frames, out)
    g.add(stage)
    async with g:
        await asyncio.wait_for(g.end_of_stream.wait(), 5)
        await asyncio.sleep(0.1)
    assert src.i == 40  # the source ran to the end at its own pace
    assert len(slow.seen) < 20  # the slow node saw only some items...
    assert slow.seen == sorted(slow.seen)  # ...in order...
    assert stage.stats.skipped > 0  # ...and the skips were counted
    assert all(not t.startswith("MainThread") for t in slow.threads)  # CPU work ran off the loop


async def test_failing_node_is_restarted_and_counted() -> None:
    src = ListSource(80, period_s=0.002)
    g = Graph(Config(), Bus())
    frames, out = g.slot("frames"), g.slot("out")
    g.add(SourceStage(src, g, frames))
    # Far apart: items arriving during the restart back-off are skipped, not queued.
    node = Collect("flaky", fail_on={3, 50})
    stage = MapStage(node, g, frames, out)
    g.add(stage)
    async with g:
        await asyncio.wait_for(g.end_of_stream.wait(), 5)
        await asyncio.sleep(0.05)
    snap = stage.stats.snapshot()
    assert snap["restarts"] == 2 and snap["errors"] == 2
    assert node.opened == 3
    assert snap["state"] == "ok"  # recovered
    assert node.seen[-1] == 79  # and kept going to the end


async def test_lockstep_processes_every_item_exactly_once() -> None:
    src = ListSource(50)
    g = Graph(Config(), Bus(), lockstep=True)
    frames, mid, done = g.slot("frames"), g.slot("mid"), g.slot("done")
    g.add(SourceStage(src, g, frames, done=done))
    a, b = Collect("a", delay_s=0.001), Collect("b")
    g.add(MapStage(a, g, frames, mid))
    g.add(MapStage(b, g, mid, done, threaded=False))
    async with g:
        await asyncio.wait_for(g.end_of_stream.wait(), 10)
    assert a.seen == list(range(50)) and b.seen == list(range(50))


async def test_lockstep_does_not_hang_on_a_failed_item() -> None:
    src = ListSource(10)
    g = Graph(Config(), Bus(), lockstep=True, lockstep_timeout_s=30)
    frames, done = g.slot("frames"), g.slot("done")
    g.add(SourceStage(src, g, frames, done=done))
    node = Collect("a", fail_on={4})
    g.add(MapStage(node, g, frames, done))
    t0 = time.monotonic()
    async with g:
        await asyncio.wait_for(g.end_of_stream.wait(), 10)
    assert time.monotonic() - t0 < 5
    assert node.seen == [0, 1, 2, 3, 5, 6, 7, 8, 9]


def test_stats_percentiles_and_rate() -> None:
    now = [0.0]
    st = NodeStats(clock=lambda: now[0])
    for i in range(100):
        now[0] = i * 0.01
        st.record(0.001 * (i + 1))
    snap = st.snapshot()
    assert snap["p50_ms"] == pytest.approx(50.5, abs=0.6)
    assert snap["p99_ms"] == pytest.approx(99.0, abs=1.1)
    assert snap["hz"] == pytest.approx(100.0, rel=0.02)
    now[0] += 5.0
    assert st.snapshot()["hz"] == 0.0
    assert st.snapshot()["last_output_age_s"] == pytest.approx(5.0)


def test_graph_refuses_duplicate_names() -> None:
    g = Graph(Config(), Bus())
    g.slot("x")
    with pytest.raises(ValueError, match="twice"):
        g.slot("x")

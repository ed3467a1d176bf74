"""The dataflow engine: latest-value slots, per-node statistics, supervised stages, the graph.

A stage owns one node. It waits for a newer value on its trigger slot (skipping any it missed:
a slow consumer never blocks its producer), reads the latest value of its side slots, runs the
node's ``process`` off the event loop when the node is CPU-bound, and puts the result on its
output slot. A node that raises is counted, re-opened and continued; it never stops the graph.

``lockstep`` mode is for offline processing: the source emits the next frame only once the
frame before has left the graph, and a stage waits for side inputs of the same frame, so every
frame is processed exactly once, as fast as the nodes allow, with the same nodes and wiring (on
the event loop: with one frame in flight, thread hand-offs would only add their cost).
"""

from __future__ import annotations

import asyncio
import bisect
import logging
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Generic, Literal, Protocol, TypeVar

import numpy as np

log = logging.getLogger("handtrack.engine")

T = TypeVar("T")
NodeState = Literal["starting", "ok", "waiting", "error"]


class Slot(Generic[T]):
    """Holds the latest value put on an edge, with a version that counts every put."""

    def __init__(self, name: str):
        self.name = name
        self.version = 0
        self.value: T | None = None
        self._changed = asyncio.Event()

    def put(self, value: T) -> None:
        self.value = value
        self.version += 1
        # Wake every waiter, then give later waiters a fresh event.
        self._changed.set()
        self._changed = asyncio.Event()

    def latest(self) -> tuple[int, T | None]:
        return self.version, self.value

    async def next(self, after: int) -> tuple[int, T]:
        """The newest value with version > ``after``; waits while there is none."""
        while self.version <= after:
            await self._changed.wait()
        assert self.value is not None
        return self.version, self.value


# Processing-time histogram bounds (seconds), for /metrics: sub-millisecond nodes to a slow camera.
HIST_BOUNDS_S = (0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0)


class NodeStats:
    """Rate, processing-time percentiles and histogram, output age and state of one node."""

    RATE_WINDOW_S = 2.0

    def __init__(self, clock: Callable[[], float] = time.monotonic, window: int = 300):
        self._clock = clock
        self._durations: deque[float] = deque(maxlen=window)
        self._outputs: deque[float] = deque(maxlen=2000)
        self.state: NodeState = "starting"
        self.reason: str | None = None
        self.restarts = 0
        self.errors = 0
        self.processed = 0
        self.skipped = 0
        self.bad = 0
        self.last_output: float | None = None
        self.last_error_at: float | None = None
        self.hist_counts = [0] * (len(HIST_BOUNDS_S) + 1)  # per bucket (not cumulative); last: +Inf
        self.hist_sum_s = 0.0

    def record(self, duration_s: float) -> None:
        now = self._clock()
        self.hist_counts[bisect.bisect_left(HIST_BOUNDS_S, duration_s)] += 1
        self.hist_sum_s += duration_s
        self._durations.append(duration_s)
        self._outputs.append(now)
        self.last_output = now
        self.processed += 1

    def set_state(self, state: NodeState, reason: str | None = None) -> None:
        self.state = state
        self.reason = reason

    def failed(self, exc: BaseException) -> None:
        self.errors += 1
        self.last_error_at = self._clock()
        self.set_state("error", f"{type(exc).__name__}: {exc}")

    def hz(self) -> float:
        now = self._clock()
        recent = [t for t in self._outputs if t > now - self.RATE_WINDOW_S]
        if len(recent) < 2:
            return 0.0
        span = recent[-1] - recent[0]
        return (len(recent) - 1) / span if span > 0 else 0.0

    def snapshot(self) -> dict[str, Any]:
        now = self._clock()
        d = np.asarray(self._durations, dtype=np.float64) * 1000.0
        return {
            "hz": round(self.hz(), 2),
            "p50_ms": round(float(np.percentile(d, 50)), 3) if d.size else None,
            "p99_ms": round(float(np.percentile(d, 99)), 3) if d.size else None,
            "last_output_age_s": round(now - self.last_output, 3) if self.last_output is not None else None,
            "state": self.state,
            "reason": self.reason,
            "restarts": self.restarts,
            "errors": self.errors,
            "processed": self.processed,
            "skipped": self.skipped,
            "bad_frames": self.bad,
        }


class Node(Protocol):
    """What every node offers the engine. ``process`` is synchronous and never touches asyncio."""

    name: str

    def open(self) -> None: ...

    def close(self) -> None: ...


class Source(Node, Protocol):
    """A frame source: ``read`` returns the next item, or None at the end of the stream."""

    def read(self) -> Any: ...

    def period_s(self) -> float | None: ...


class EndOfStream(Exception):
    """Raised inside a source stage when its source has no more frames."""


@dataclass
class StageSpec:
    name: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    threaded: bool


class Stage:
    """Base for supervised loops; subclasses implement ``step`` (one unit of work)."""

    threaded = True

    def __init__(self, node: Any, graph: Graph):
        self.node: Any = node
        self.name = node.name
        self.graph = graph
        self.stats = NodeStats(graph.clock)

    def spec(self) -> StageSpec:
        raise NotImplementedError

    async def step(self) -> None:
        raise NotImplementedError

    def prepare(self) -> None:
        """Called before (re)opening the node."""

    def reconfigure(self, old: Any, new: Any) -> None:
        """Called by ``Graph.set_config`` with the configuration before and after a change."""

    async def _call(self, fn: Callable[..., T], *args: Any) -> T:
        # Live, CPU-bound nodes run off the loop so the branches overlap and the server stays
        # responsive. In lockstep one frame is in the graph at a time and nothing else is served:
        # the thread hand-offs would cost more than they move (measured: 0.7 ms a frame in track).
        if self.threaded and not self.graph.lockstep:
            return await asyncio.to_thread(fn, *args)
        return fn(*args)

    async def run(self) -> None:
        """Open the node, then step until cancelled; restart with back-off after any failure."""
        failures = 0
        opened = False
        while True:
            try:
                if not opened:
                    self.prepare()
                    await self._call(self.node.open)
                    opened = True
                await self.step()
                failures = 0
            except asyncio.CancelledError:
                raise
            except EndOfStream:
                self.stats.set_state("waiting", "end of recording")
                self.graph.end_of_stream.set()
                return
            except Exception as exc:
                failures += 1
                self.stats.failed(exc)
                log.warning("node %s failed (%d in a row): %s", self.name, failures, exc, exc_info=failures == 1)
                await asyncio.sleep(min(2.0, 0.02 * 2 ** (failures - 1)))
                try:
                    await self._call(self.node.close)
                except Exception:
                    log.exception("node %s failed to close", self.name)
                opened = False
                self.stats.restarts += 1
                self.graph.on_failure(self.name)

    def close(self) -> None:
        try:
            self.node.close()
        except Exception:
            log.exception("node %s failed to close", self.name)


class SourceStage(Stage):
    """Reads frames from a source, paced by the source's period (none when offline or lockstep)."""

    def __init__(self, node: Source, graph: Graph, out: Slot[Any], done: Slot[Any] | None = None,
                 check: Callable[[Any], str | None] | None = None,
                 rebuild: tuple[Callable[[Any], Any], Callable[[Any], Source]] | None = None):
        super().__init__(node, graph)
        self.source = node
        self.out = out
        self.check = check  # why a frame is unusable (counted and skipped), or None
        self.done = done  # lockstep: the slot whose value marks a frame as finished
        # (key, make): a config change that changes key(config) swaps in make(config)
        self.rebuild = rebuild
        self._next_t: float | None = None
        self._last_seq = -1
        self._pending: Source | None = None
        self._failures_at_emit = 0
        self._emit_t = 0.0

    def replace(self, source: Source) -> None:
        """Swap in a new source before the next read (config change); the old one is closed."""
        self._pending = source

    def reconfigure(self, old: Any, new: Any) -> None:
        if self.rebuild is not None:
            key, make = self.rebuild
            if key(old) != key(new):
                self.replace(make(new))

    def prepare(self) -> None:
        # A failing source (a camera that is not there) is replaced before the next attempt to open.
        if self._pending is not None:
            self.source, self._pending = self._pending, None
            self.node = self.source
            self._next_t = None

    def spec(self) -> StageSpec:
        return StageSpec(self.name, (), (self.out.name,), True)

    async def _wait_done(self) -> None:
        assert self.done is not None
        done = self.done

        def finished() -> bool:
            # The frame left the graph, or a node failed on it (it never will).
            return (getattr(done.value, "seq", -1) >= self._last_seq
                    or self.graph.failures != self._failures_at_emit)

        if await self.graph.until(finished, (done,)):
            if getattr(done.value, "seq", -1) >= self._last_seq:
                self.graph.frame_times_s.append(time.perf_counter() - self._emit_t)
        else:
            log.warning("frame %d did not leave the graph in time", self._last_seq)

    async def step(self) -> None:
        if self._pending is not None:
            await self._call(self.source.close)
            self.prepare()
            await self._call(self.source.open)
        if self.done is not None and self._last_seq >= 0:
            await self._wait_done()
        period = None if self.graph.lockstep else self.source.period_s()
        if period:
            now = self.graph.clock()
            if self._next_t is None or now - self._next_t > period:
                self._next_t = now  # late by more than a frame: restart the schedule, do not burst
            delay = self._next_t - now
            if delay > 0:
                await asyncio.sleep(delay)
            self._next_t += period
        t0 = time.perf_counter()
        # A source that only hands over frames from memory is read on the loop: a thread hop
        # would cost more than the read. Drivers and the render worker may block: off the loop.
        frame = self.source.read() if getattr(self.source, "blocking", True) is False else \
            await self._call(self.source.read)
        if frame is None:
            raise EndOfStream
        problem = self.check(frame) if self.check is not None else None
        if problem is not None:
            self.stats.bad += 1
            self.stats.set_state("ok", f"skipped a bad frame ({self.stats.bad} so far): {problem}")
            log.warning("skipped a bad frame: %s", problem)
            return
        self.stats.record(time.perf_counter() - t0)
        self.stats.set_state("ok")
        self._last_seq = frame.seq
        self._failures_at_emit = self.graph.failures
        self._emit_t = time.perf_counter()
        self.out.put(frame)


@dataclass(frozen=True)
class Side:
    """A side input. ``required(seq, config)``: in lockstep, the frame whose value must be there
    before the stage runs on frame ``seq`` (default: that very frame; -1: never wait)."""

    slot: Slot[Any]
    required: Callable[[int, Any], int] | None = None


class MapStage(Stage):
    """Calls ``process(config, trigger, *sides)`` for each new trigger value."""

    def __init__(
        self,
        node: Any,
        graph: Graph,
        trigger: Slot[Any],
        out: Slot[Any] | None,
        sides: Sequence[Slot[Any] | Side] = (),
        threaded: bool = True,
    ):
        super().__init__(node, graph)
        self.trigger = trigger
        self._sides = tuple(s if isinstance(s, Side) else Side(s) for s in sides)
        self.sides = tuple(s.slot for s in self._sides)
        self.out = out
        self.threaded = threaded
        self._seen = 0
        self._failures_seen = 0

    def spec(self) -> StageSpec:
        outs = (self.out.name,) if self.out is not None else ()
        return StageSpec(self.name, (self.trigger.name, *(s.name for s in self.sides)), outs, self.threaded)

    async def _side_values(self, seq: int) -> list[Any]:
        if self.graph.lockstep:
            # Offline: wait for the side inputs this frame needs, so results are deterministic.
            cfg = self.graph.config
            need = [seq if s.required is None else s.required(seq, cfg) for s in self._sides]

            def ready() -> bool:
                return (all(n < 0 or getattr(s.slot.value, "seq", -1) >= n
                            for s, n in zip(self._sides, need, strict=True))
                        or self.graph.failures != self._failures_seen)

            await self.graph.until(ready, self.sides)
        return [s.value for s in self.sides]

    async def step(self) -> None:
        version, item = await self.trigger.next(self._seen)
        if self._seen and version > self._seen + 1:
            self.stats.skipped += version - self._seen - 1
        self._seen = version
        self._failures_seen = self.graph.failures
        cfg = self.graph.config
        wants = getattr(self.node, "wants", None)
        if wants is not None and not wants(cfg, item):
            if self.stats.state == "starting":
                self.stats.set_state("ok")
            return  # e.g. a detector's off frame: no thread hop for nothing
        sides = await self._side_values(getattr(item, "seq", 0))
        t0 = time.perf_counter()
        result = await self._call(self.node.process, cfg, item, *sides)
        self.stats.record(time.perf_counter() - t0)
        waiting = getattr(self.node, "waiting_reason", None)
        self.stats.set_state("waiting" if waiting else "ok", waiting)
        if self.out is not None and result is not None:
            self.out.put(result)


class TimerStage(Stage):
    """Calls ``tick(config)`` on the event loop every ``period_s`` (cheap bookkeeping only)."""

    threaded = False

    def __init__(self, node: Any, graph: Graph, period_s: float, reads: Sequence[Slot[Any]] = ()):
        super().__init__(node, graph)
        self.period_s = period_s
        self.reads = tuple(reads)

    def spec(self) -> StageSpec:
        return StageSpec(self.name, tuple(s.name for s in self.reads), (), False)

    async def step(self) -> None:
        await asyncio.sleep(self.period_s)
        t0 = time.perf_counter()
        self.node.tick(self.graph.config)
        self.stats.record(time.perf_counter() - t0)
        self.stats.set_state("ok")


class Graph:
    """A set of stages sharing one configuration snapshot, one bus and one clock.

    ``config`` is swapped whole by ``set_config``; stages read it once per item, so a change is
    applied from the next frame on and never half-way through one.
    """

    def __init__(
        self,
        config: Any,
        bus: Any,
        *,
        lockstep: bool = False,
        clock: Callable[[], float] = time.monotonic,
        lockstep_timeout_s: float = 10.0,
    ):
        self.config = config
        self.bus = bus
        self.lockstep = lockstep
        self.clock = clock
        self.lockstep_timeout_s = lockstep_timeout_s
        self.stages: list[Stage] = []
        self.slots: dict[str, Slot[Any]] = {}
        self.end_of_stream = asyncio.Event()
        self._tasks: list[asyncio.Task[None]] = []
        self.failures = 0
        self._failed = asyncio.Event()
        self.frame_times_s: list[float] = []  # lockstep: time each frame spent in the graph
        self.started_at: float | None = None

    def slot(self, name: str) -> Slot[Any]:
        if name in self.slots:
            raise ValueError(f"slot {name!r} defined twice")
        s: Slot[Any] = Slot(name)
        self.slots[name] = s
        return s

    def add(self, stage: Stage) -> Stage:
        if any(s.name == stage.name for s in self.stages):
            raise ValueError(f"node name {stage.name!r} used twice")
        self.stages.append(stage)
        return stage

    def stage(self, name: str) -> Stage:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def set_config(self, config: Any) -> None:
        old, self.config = self.config, config
        for s in self.stages:
            s.reconfigure(old, config)

    def on_failure(self, name: str) -> None:
        self.failures += 1  # lockstep stages stop waiting for a frame a node failed on
        self._failed.set()
        self._failed = asyncio.Event()

    async def until(self, condition: Callable[[], bool], slots: Sequence[Slot[Any]]) -> bool:
        """Lockstep: wait until ``condition()`` holds, re-checking whenever one of ``slots`` gets a
        value or a node fails (no polling: a polling loop would take the GIL from the very nodes
        it waits for). False after ``lockstep_timeout_s``."""
        deadline = self.clock() + self.lockstep_timeout_s
        while not condition():
            left = deadline - self.clock()
            if left <= 0:
                return False
            # Events are taken before the next check, on the loop thread: no put can slip between.
            waits = [asyncio.ensure_future(e.wait()) for e in (*(s._changed for s in slots), self._failed)]
            try:
                await asyncio.wait(waits, timeout=left, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for w in waits:
                    w.cancel()
        return True

    async def start(self) -> None:
        if self._tasks:
            raise RuntimeError("graph already running")
        self.started_at = self.clock()
        self.end_of_stream.clear()
        self._tasks = [asyncio.create_task(s.run(), name=f"node:{s.name}") for s in self.stages]

    async def stop(self) -> None:
        tasks, self._tasks = self._tasks, []
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for s in self.stages:
            s.close()

    @property
    def running(self) -> bool:
        return bool(self._tasks)

    async def __aenter__(self) -> Graph:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def node_stats(self) -> dict[str, dict[str, Any]]:
        return {s.name: s.stats.snapshot() for s in self.stages}

    def describe(self) -> dict[str, Any]:
        """Nodes and edges as plain data (for the status page and the docs)."""
        specs = [s.spec() for s in self.stages]
        producers = {o: sp.name for sp in specs for o in sp.outputs}
        edges = [
            {"from": producers[i], "to": sp.name, "slot": i} for sp in specs for i in sp.inputs if i in producers
        ]
        nodes = [{"name": sp.name, "inputs": list(sp.inputs), "outputs": list(sp.outputs),
                  "off_loop": sp.threaded} for sp in specs]
        return {"nodes": nodes, "edges": edges}

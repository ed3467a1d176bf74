"""The graph's health state machine and the monitor node that drives it.

States: ``starting`` (nothing published yet), ``tracking``, ``waiting`` (no input to trust: the
reason says which), ``error`` (a node is failing: the reason names it). Any state may follow any
other, except that nothing returns to ``starting``.
"""

from __future__ import annotations

import time
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from pipeline.publish import output_frame, waiting_message

if TYPE_CHECKING:
    from pipeline.config import Config
    from pipeline.engine import Graph


class GraphState(StrEnum):
    STARTING = "starting"
    TRACKING = "tracking"
    WAITING = "waiting"
    ERROR = "error"


class IllegalTransition(RuntimeError):
    pass


class Health:
    """Current state, reason and the time it was entered; ``transition`` refuses illegal moves."""

    def __init__(self, clock: Any = time.monotonic):
        self._clock = clock
        self.state = GraphState.STARTING
        self.reason: str | None = "graph starting"
        self.since = clock()
        self.transitions = 0

    def transition(self, new: GraphState, reason: str | None) -> None:
        if new is GraphState.STARTING and self.state is not GraphState.STARTING:
            raise IllegalTransition(f"{self.state.value} -> starting")
        if new is not self.state:
            self.state = new
            self.since = self._clock()
            self.transitions += 1
        self.reason = reason


class HealthMonitor:
    """Ticks on the event loop; reads node statistics and the latest pose, sets ``health``.

    When frames stop (source stalled or dead) the selector publishes nothing, so the monitor
    publishes a ``waiting`` ``/hand_followed`` message itself, at most once per wait timeout, so
    that subscribers learn why the stream went quiet.
    """

    name = "health"
    waiting_reason = None

    def __init__(self, graph: Graph, source_name: str, pose_slot: str):
        self.graph = graph
        self.health = Health(graph.clock)
        self._source = source_name
        self._pose_slot = pose_slot
        self._last_stale_pub = -1e18

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def _assess(self, cfg: Config) -> tuple[GraphState, str | None, bool]:
        g = self.graph
        now = g.clock()
        timeout = cfg.health.wait_timeout_s
        for st in g.stages:
            if st.stats.state == "error":
                return GraphState.ERROR, f"node {st.name}: {st.stats.reason}", True
        src = g.stage(self._source).stats
        if src.state == "waiting":
            return GraphState.WAITING, src.reason, True
        if src.last_output is None:
            started = g.started_at if g.started_at is not None else now
            if now - started > timeout:
                return GraphState.WAITING, "no frame from the source yet", True
            return GraphState.STARTING, "graph starting", False
        if now - src.last_output > timeout:
            return GraphState.WAITING, f"no frame from the source for {now - src.last_output:.1f} s", True
        pose = g.slots[self._pose_slot].value
        if pose is None:
            return GraphState.STARTING, "waiting for the first estimate", False
        sel = g.stage("selector").stats
        if sel.last_output is not None and now - sel.last_output > timeout:
            return GraphState.WAITING, f"no estimate from the skin branch for {now - sel.last_output:.1f} s", True
        if pose.state == "waiting":
            return GraphState.WAITING, pose.reason, False
        return GraphState.TRACKING, None, False

    def tick(self, cfg: Config) -> None:
        state, reason, stale = self._assess(cfg)
        if state is GraphState.STARTING and self.health.state is not GraphState.STARTING:
            state = GraphState.WAITING  # nothing returns to starting
        self.health.transition(state, reason)
        now = self.graph.clock()
        if stale and not self.graph.lockstep and now - self._last_stale_pub >= cfg.health.wait_timeout_s:
            self._last_stale_pub = now
            pose = self.graph.slots[self._pose_slot].value
            seq = pose.seq if pose is not None else -1
            fid = output_frame(cfg).frame_id
            self.graph.bus.publish("/hand_followed", waiting_message(seq, time.time(), fid, reason))

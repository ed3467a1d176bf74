"""The graph of ``handtrack fuse``: N cameras' outputs over Zenoh -> one fused hand.

    zenoh_in ──ticks──> fuse ──fused──> (bus: /hand_followed with "cameras" and "rejected")
       │ (inbox: every report, in arrival order)
    fuse_health: ticks, per-camera state and age, the error-and-wait state

``zenoh_in`` subscribes to ``handtrack/<name>/hand_followed`` of every camera in ``fuse.cameras``
(Zenoh calls back on its own threads: reports go into a locked inbox, so none is lost when the
fusion is busy; the slot only says "there is more"). The server in front is the same as for
``serve`` (WebSocket, REST, rosbridge, Zenoh output as ``handtrack/<fuse.name>/...``).
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from pipeline import zenohsession
from pipeline.bus import Bus
from pipeline.config import Config
from pipeline.engine import Graph, MapStage, SourceStage, TimerStage
from pipeline.fuse import CameraReport, FuseCore, FusedHand, report_from_message
from pipeline.messages import Vec3
from pipeline.publish import message, position

log = logging.getLogger("handtrack.fuse")

INBOX_MAX = 4096  # reports kept while the fusion is busy (about a minute of 2 cameras at 30 Hz)


@dataclass(frozen=True)
class Tick:
    """New reports are in the inbox (``seq``: how many ticks so far)."""

    seq: int
    stamp_s: float


class ZenohReports:
    """The source: subscribes to each configured camera's ``hand_followed`` key expression."""

    name = "zenoh_in"

    def __init__(self, config: Config, clock: Any = time.monotonic):
        self.config = config
        self.clock = clock
        self.inbox: deque[tuple[str, bytes, float]] = deque(maxlen=INBOX_MAX)
        self._ready = threading.Event()
        self._session: Any = None
        self._subs: list[Any] = []
        self._seq = 0

    def open(self) -> None:
        self._session = zenohsession.acquire(self.config.zenoh)
        for cam in self.config.fuse.cameras:
            key = f"handtrack/{cam.name}/hand_followed"
            self._subs.append(self._session.declare_subscriber(key, self._on_sample(cam.name)))
        log.info("fusing %s over Zenoh", ", ".join(c.name for c in self.config.fuse.cameras) or "no camera")

    def _on_sample(self, camera: str) -> Any:
        def cb(sample: Any) -> None:  # a Zenoh thread: no parsing here, just queue it
            self.inbox.append((camera, sample.payload.to_bytes(), self.clock()))
            self._ready.set()

        return cb

    def close(self) -> None:
        for s in self._subs:
            try:
                s.undeclare()
            except Exception:  # the session may be gone already
                log.debug("undeclare failed", exc_info=True)
        self._subs = []
        if self._session is not None:
            zenohsession.release(self._session)
            self._session = None

    def period_s(self) -> float | None:
        return None

    def read(self) -> Tick:
        """Blocks (off the loop) until reports are in, at most 0.2 s (an empty tick keeps the
        stage alive, and the health monitor sees the silence)."""
        self._ready.wait(0.2)
        self._ready.clear()
        self._seq += 1
        return Tick(self._seq, time.time())

    def drain(self) -> list[tuple[str, bytes, float]]:
        out = []
        while self.inbox:
            out.append(self.inbox.popleft())
        return out


def _vec3(a: np.ndarray | None) -> Vec3 | None:
    return None if a is None else (float(a[0]), float(a[1]), float(a[2]))


def fused_message(f: FusedHand, frame_id: str) -> dict[str, Any]:
    """The fused ``/hand_followed``: the camera message shape plus which cameras contributed."""
    pos = _vec3(f.position)
    cov = None if f.covariance is None else tuple(float(v) for v in f.covariance.ravel())
    msg = message("/hand_followed", f.seq, f.stamp_s, frame_id, pos, "fused" if pos else None,
                  "tracking" if pos else "waiting", f.reason, cov)
    msg["velocity"] = position(_vec3(f.velocity))
    msg["skeleton"] = f.skeleton
    msg["cameras"] = list(f.cameras)
    msg["rejected"] = list(f.rejected)
    return msg


class FuseNode:
    """Fuses every report in the inbox in arrival order and publishes each fused hand."""

    name = "fuse"
    waiting_reason = None

    def __init__(self, source: ZenohReports, bus: Bus):
        self.source = source
        self.bus = bus
        self.core = FuseCore()
        self.bad = 0
        self.last: FusedHand | None = None
        self.published = 0

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def process(self, cfg: Config, tick: Tick) -> FusedHand | None:
        for camera, payload, received in self.source.drain():
            try:
                msg = json.loads(payload)
                if not isinstance(msg, dict):
                    raise TypeError(f"a JSON {type(msg).__name__}, not an object")
                report = report_from_message(camera, msg, received, cfg)
            except (ValueError, TypeError, KeyError) as exc:
                self.bad += 1  # a broken message is counted and skipped, the rest of the batch goes on
                log.warning("bad report from %s: %s", camera, exc)
                continue
            self.feed(cfg, report)
        return self.last

    def feed(self, cfg: Config, report: CameraReport) -> None:
        fused = self.core.update(report, cfg.fuse)
        if fused is not None:
            self.last = fused
            self.published += 1
            self.bus.publish("/hand_followed", fused_message(fused, cfg.robot.base_frame_id))


class FuseMonitor:
    """Health of the fusion: tracking, or waiting with the reason (which cameras are dead or
    stale, or that none sees the hand). While no report comes at all it publishes a waiting
    ``/hand_followed`` every ``max_age_s``-ish tick, so subscribers learn why the stream stopped."""

    name = "fuse_health"

    def __init__(self, node: FuseNode, bus: Bus, clock: Any = time.monotonic):
        self.node = node
        self.bus = bus
        self.clock = clock
        self.state = "starting"
        self.reason: str | None = "no camera report yet"
        self.cameras: dict[str, dict[str, Any]] = {}

    def open(self) -> None:
        pass

    def close(self) -> None:
        pass

    def tick(self, cfg: Config) -> None:
        fc = cfg.fuse
        self.cameras = self.node.core.states(self.clock(), fc)
        if not fc.cameras:
            self.state, self.reason = "waiting", "fuse.cameras is empty: nothing to fuse"
            return
        last = self.node.last
        live = [n for n, s in self.cameras.items() if s["state"] not in ("dead", "stale", "waiting")]
        if not live:
            down = ", ".join(f"{n}: {s['state']}" for n, s in self.cameras.items())
            self.state, self.reason = "waiting", f"no camera reports ({down})"
            msg = message("/hand_followed", -1, time.time(), cfg.robot.base_frame_id, None, None, "waiting",
                          self.reason)
            msg["cameras"], msg["rejected"] = [], []
            self.bus.publish("/hand_followed", msg)
            return
        if last is not None and last.position is not None:
            self.state, self.reason = "tracking", None
        else:
            self.state = "waiting"
            self.reason = last.reason if last is not None else "no fused hand yet"


class FuseGraph(Graph):
    """What the server reads of ``handtrack fuse``: the same ``health`` shape as the tracking
    graph, plus ``cameras`` (per camera: state, reason, age_s, reports, contributed, rejected)."""

    source_stage: SourceStage
    fuse: FuseNode
    monitor: FuseMonitor

    def _new_source(self, config: Config) -> ZenohReports:
        src = ZenohReports(config, self.clock)
        self.fuse.source = src
        return src

    def health(self) -> dict[str, Any]:
        core = self.fuse.core
        return {
            "state": self.monitor.state,
            "reason": self.monitor.reason,
            "nodes": self.node_stats(),
            "selected": {c: s.contributed for c, s in core.cameras.items()},
            "clients": self.bus.stats(),
            "cameras": self.monitor.cameras,
            "disagreements": core.disagreements,
            "bad_reports": self.fuse.bad,
        }


def _subscription_key(cfg: Config) -> tuple[Any, ...]:
    return (cfg.fuse.cameras, cfg.zenoh)


def build_fuse_graph(config: Config, bus: Bus | None = None) -> FuseGraph:
    bus = bus if bus is not None else Bus()
    g = FuseGraph(config, bus)
    ticks, fused = g.slot("ticks"), g.slot("fused")
    source = ZenohReports(config, g.clock)
    g.fuse = FuseNode(source, bus)
    # New cameras or endpoints: subscribe again (the fusion keeps its state).
    g.source_stage = SourceStage(source, g, ticks, rebuild=(_subscription_key, g._new_source))
    g.add(g.source_stage)
    g.add(MapStage(g.fuse, g, ticks, fused, threaded=False))
    g.monitor = FuseMonitor(g.fuse, bus, g.clock)
    g.add(TimerStage(g.monitor, g, 0.1, reads=[fused]))
    return g

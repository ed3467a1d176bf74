"""Zenoh output: every topic the server has, on ``handtrack/<camera.name>/...`` key expressions,
with the JSON payloads of the WebSocket API (``/hand_followed`` -> ``.../hand_followed``,
``/object``, ``/skeleton_hand``, the joints -> ``.../joints/<name>``, and ``.../health`` every
``zenoh.health_period_s``). Any Zenoh client subscribes (``handtrack/*/hand_followed``); ROS 2
reaches it through the Zenoh bridge for ROS 2 or ``rmw_zenoh``.

A tap on the bus (called in each publish, so a message goes out at once, with no queue or task
wake-up in between) beside the graph: the graph knows nothing of it. Off: no
session. An endpoint that cannot be reached: the server runs on and ``/api/health`` says so under
``zenoh``, retrying every ``RETRY_S``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from typing import Any

from pipeline import zenohsession
from pipeline.publish import JOINT_TOPICS

log = logging.getLogger("handtrack.zenoh")

RETRY_S = 2.0


def key_of(camera: str, topic: str) -> str:
    name = topic.lstrip("/")
    return f"handtrack/{camera}/joints/{name}" if topic in JOINT_TOPICS else f"handtrack/{camera}/{name}"


class ZenohOutput:
    """Runs while the app runs; follows ``zenoh.*`` and ``camera.name`` in the running config."""

    def __init__(self) -> None:
        self.state = "off"  # off | connecting | connected | unreachable
        self.reason: str | None = None
        self.published = 0
        self.session: Any = None
        self._pubs: dict[str, Any] = {}

    def snapshot(self) -> dict[str, Any]:
        return {"state": self.state, "reason": self.reason, "published": self.published}

    def _close(self) -> None:
        for p in self._pubs.values():
            with contextlib.suppress(Exception):  # closing anyway
                p.undeclare()
        self._pubs = {}
        if self.session is not None:
            try:
                zenohsession.release(self.session)
            except Exception:
                log.exception("closing the Zenoh session")
            self.session = None

    def _put(self, key: str, text: str) -> None:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self.session.declare_publisher(key)
        pub.put(text)
        self.published += 1

    async def run(self, app: Any) -> None:
        graph = app.state.graph
        while True:
            cfg = graph.config
            zc = cfg.zenoh
            if not zc.enabled:
                self.state, self.reason = "off", None
                await asyncio.sleep(0.5)
                continue
            key = (zc, cfg.camera.name)
            self.state, self.reason = "connecting", None
            try:
                self.session = await asyncio.to_thread(zenohsession.acquire, zc)
            except ImportError:
                self.state, self.reason = "unreachable", "the eclipse-zenoh package is not installed"
                await asyncio.sleep(RETRY_S)
                continue
            except Exception as exc:  # zenoh raises ZError for any endpoint problem
                self.state, self.reason = "unreachable", f"{type(exc).__name__}: {str(exc).split(' at ')[0]}"
                log.warning("Zenoh: %s (retrying every %.0f s)", self.reason, RETRY_S)
                await asyncio.sleep(RETRY_S)
                continue
            self.state = "connected"
            log.info("Zenoh session open (%s), publishing handtrack/%s/...", zc.mode, cfg.camera.name)
            cam = cfg.camera.name

            def tap(topic: str, text: str, cam: str = cam) -> None:
                # Called in the bus's publish: sent at once, no queue, no task to wake.
                try:
                    self._put(key_of(cam, topic), text)
                except Exception as exc:  # a broken session must not break the publisher
                    self.reason = f"{type(exc).__name__}: {exc}"

            graph.bus.add_tap(tap)
            try:
                await self._publish(graph, key)
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # a session that broke: say so, start again
                self.state, self.reason = "unreachable", f"{type(exc).__name__}: {exc}"
                log.warning("Zenoh: %s", self.reason)
                await asyncio.sleep(RETRY_S)
            finally:
                graph.bus.remove_tap(tap)
                self._close()

    async def _publish(self, graph: Any, key: Any) -> None:
        """Health every ``health_period_s``, until the Zenoh config or the camera name changes."""
        next_health = 0.0
        while (graph.config.zenoh, graph.config.camera.name) == key:
            await asyncio.sleep(0.1)
            cam = graph.config.camera.name
            now = time.monotonic()
            if now >= next_health:
                next_health = now + graph.config.zenoh.health_period_s
                h = graph.health()
                self._put(f"handtrack/{cam}/health", json.dumps(
                    {"camera": cam, "stamp": time.time(), "state": h["state"], "reason": h["reason"],
                     "selected": h["selected"]}, separators=(",", ":")))

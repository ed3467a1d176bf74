"""WebSocket streams: ``/ws/hand`` (``/hand_followed``, optionally with predictions at a rate) and
``/ws/stream?topics=...`` (any topic).

Each client has its own small queue on the bus (``server.client_queue``): a slow client loses its
oldest messages (counted), never delays the pipeline or other clients. A send that stays stuck for
``server.client_timeout_s`` closes the connection; the WebSocket ping (same timeout) catches a
client that stopped reading altogether.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Callable, Coroutine
from typing import Any

from fastapi import APIRouter, WebSocket
from starlette.websockets import WebSocketDisconnect

from pipeline.bus import Bus, Subscription
from pipeline.predict import predict, predictable
from pipeline.publish import TOPICS
from server.security import admit

router = APIRouter(tags=["streams"])


async def race(*coros: Coroutine[Any, Any, None]) -> None:
    """Run the coroutines until the first one ends (the client left, or a send timed out), then
    cancel and reap the others: no task outlives its connection."""
    tasks = [asyncio.create_task(c) for c in coros]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, OSError,
                                     TimeoutError):
                await t


def status(msg: str, **extra: object) -> str:
    return json.dumps({"op": "status", "level": "error", "msg": msg, **extra})


async def relay(ws: WebSocket, bus: Bus, sub: Subscription,
                pump: Callable[[], Coroutine[Any, Any, None]] | None = None) -> None:
    """Run ``pump`` (default: forward every queued message) until the client goes away."""
    timeout = ws.app.state.graph.config.server.client_timeout_s

    async def send(text: str) -> None:
        await asyncio.wait_for(ws.send_text(text), timeout)

    async def forward() -> None:
        while True:
            await send(await sub.get())

    async def listen() -> None:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            await send(status("this stream is read-only; it accepts no messages"))

    try:
        await race((pump or forward)(), listen())
    finally:
        bus.unsubscribe(sub)
        with contextlib.suppress(RuntimeError, OSError):
            await ws.close()


@router.websocket("/ws/hand")
async def ws_hand(ws: WebSocket, rate: float | None = None) -> None:
    """One JSON message per processed frame on ``/hand_followed``; with ``rate=HZ``, predicted
    positions (``source: "predicted"``) at that rate in between, up to ``predict.max_horizon_s``
    after the last real estimate and never while waiting."""
    if not await admit(ws):
        return
    await ws.accept()
    graph = ws.app.state.graph
    cfg = graph.config
    if rate is not None and not 0 < rate <= cfg.predict.max_rate_hz:
        await ws.send_text(status(f"rate must be in (0, {cfg.predict.max_rate_hz:g}] Hz, got {rate:g}"))
        await ws.close(code=1008)
        return
    sub = graph.bus.subscribe(frozenset({"/hand_followed"}), cfg.server.client_queue)
    if rate is None:
        await relay(ws, graph.bus, sub)
        return

    period = 1.0 / rate
    timeout = cfg.server.client_timeout_s

    async def pump() -> None:
        anchor: dict[str, object] | None = None
        next_t = time.monotonic() + period
        while True:
            # Real messages go out as they come; between them, a prediction at every tick.
            while (text := sub.get_nowait()) is not None:
                await asyncio.wait_for(ws.send_text(text), timeout)
                msg = json.loads(text)
                anchor = msg if predictable(msg) else None
            now = time.monotonic()
            if now >= next_t:
                next_t = max(next_t + period, now)
                if anchor is not None:
                    c = graph.config
                    pred = predict(anchor, time.time(), c.track.accel_noise, c.predict.max_horizon_s)
                    if pred is not None:
                        await asyncio.wait_for(ws.send_text(json.dumps(pred, separators=(",", ":"))), timeout)
            wait = next_t - time.monotonic()
            if wait > 0:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(sub.wait(), wait)

    await relay(ws, graph.bus, sub, pump)


@router.websocket("/ws/stream")
async def ws_stream(ws: WebSocket, topics: str | None = None) -> None:
    """Any published topics, comma separated (``/object,/left_hand,/head``); all when omitted."""
    if not await admit(ws):
        return
    await ws.accept()
    wanted = frozenset(t.strip() for t in topics.split(",") if t.strip()) if topics else frozenset(TOPICS)
    unknown = sorted(wanted - set(TOPICS))
    if unknown or not wanted:
        await ws.send_text(status(f"unknown topic(s): {', '.join(unknown) or '(none given)'}", topics=list(TOPICS)))
        await ws.close(code=1008)
        return
    graph = ws.app.state.graph
    # Joints come 15 to a frame: scale the queue so a client keeps at least a frame's worth.
    sub = graph.bus.subscribe(wanted, graph.config.server.client_queue * max(1, len(wanted)))
    await relay(ws, graph.bus, sub)

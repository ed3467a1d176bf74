"""WebSocket streams: ``/ws/hand`` (``/hand_followed``) and ``/ws/stream?topics=...`` (any topic).

Each client has its own small queue on the bus (``server.client_queue``): a slow client loses its
oldest messages, never delays the pipeline or other clients.
"""

from __future__ import annotations

import asyncio
import contextlib
import json

from fastapi import APIRouter, WebSocket
from starlette.websockets import WebSocketDisconnect

from pipeline.bus import Bus, Subscription
from pipeline.publish import TOPICS

router = APIRouter(tags=["streams"])


async def _relay(ws: WebSocket, bus: Bus, sub: Subscription) -> None:
    async def pump() -> None:
        while True:
            await ws.send_text(await sub.get())

    async def listen() -> None:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                return
            await ws.send_text(json.dumps({"op": "status", "level": "error",
                                           "msg": "this stream is read-only; it accepts no messages"}))

    tasks = [asyncio.create_task(pump()), asyncio.create_task(listen())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, OSError):
                await t
        bus.unsubscribe(sub)


@router.websocket("/ws/hand")
async def ws_hand(ws: WebSocket) -> None:
    """One JSON message per processed frame on ``/hand_followed``."""
    await ws.accept()
    graph = ws.app.state.graph
    sub = graph.bus.subscribe(frozenset({"/hand_followed"}), graph.config.server.client_queue)
    await _relay(ws, graph.bus, sub)


@router.websocket("/ws/stream")
async def ws_stream(ws: WebSocket, topics: str | None = None) -> None:
    """Any published topics, comma separated (``/object,/left_hand,/head``); all when omitted."""
    await ws.accept()
    wanted = frozenset(t.strip() for t in topics.split(",") if t.strip()) if topics else frozenset(TOPICS)
    unknown = sorted(wanted - set(TOPICS))
    if unknown or not wanted:
        await ws.send_text(json.dumps({"op": "status", "level": "error",
                                       "msg": f"unknown topic(s): {', '.join(unknown) or '(none given)'}",
                                       "topics": list(TOPICS)}))
        await ws.close(code=1008)
        return
    graph = ws.app.state.graph
    # Joints come 15 to a frame: scale the queue so a client keeps at least a frame's worth.
    sub = graph.bus.subscribe(wanted, graph.config.server.client_queue * max(1, len(wanted)))
    await _relay(ws, graph.bus, sub)

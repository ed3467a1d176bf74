"""``GET /api/health`` (state, reason, per-node figures) and ``GET /api/graph`` (its shape)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", summary="Graph state (tracking / waiting / error), reason, per-node figures")
async def health(request: Request) -> dict[str, Any]:
    h: dict[str, Any] = request.app.state.graph.health()
    zen = getattr(request.app.state, "zenoh", None)
    h["zenoh"] = zen.snapshot() if zen is not None else {"state": "off", "reason": None, "published": 0}
    return h


@router.get("/graph", summary="Nodes and edges of the running graph")
async def graph(request: Request) -> dict[str, Any]:
    return request.app.state.graph.describe()

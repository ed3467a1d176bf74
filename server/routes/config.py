"""``GET /api/config``, ``PATCH /api/config`` (all-or-nothing), ``GET /api/config/schema``."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from pipeline.config import Config, ConfigError, apply_patch

router = APIRouter(prefix="/api/config", tags=["config"])

MAX_BODY_BYTES = 64 * 1024


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a valid number")


def _error(status: int, loc: str, msg: str, kind: str) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": [{"loc": loc, "msg": msg, "type": kind}]})


@router.get("", summary="The whole running configuration")
async def get_config(request: Request) -> dict[str, Any]:
    return request.app.state.graph.config.model_dump(mode="json")


@router.get("/schema", summary="JSON schema of the configuration (for forms)")
async def get_schema() -> dict[str, Any]:
    return Config.model_json_schema()


@router.patch(
    "",
    summary="Deep-merge a partial configuration; applied from the next frame",
    description="The body is merged into the running configuration and the result is validated as a "
    "whole. On any invalid or unknown field: 422 with each field path and reason, and the running "
    "configuration is unchanged.",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"type": "object"},
                                              "example": {"skin": {"depth": {"far_m": 2.5}}}}},
        }
    },
    responses={422: {"description": "invalid field(s): detail lists loc, msg, type"}},
)
async def patch_config(request: Request) -> Any:
    body = await request.body()
    if len(body) > MAX_BODY_BYTES:
        return _error(413, "(body)", f"body larger than {MAX_BODY_BYTES} bytes", "too_large")
    try:
        patch = json.loads(body, parse_constant=_reject_constant)
    except (ValueError, UnicodeDecodeError) as exc:
        return _error(400, "(body)", f"not valid JSON: {exc}", "json_invalid")
    graph = request.app.state.graph
    try:
        new = apply_patch(graph.config, patch)
    except ConfigError as exc:
        return JSONResponse(status_code=422, content={"detail": exc.errors})
    graph.set_config(new)
    return new.model_dump(mode="json")

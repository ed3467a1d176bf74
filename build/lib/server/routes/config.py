"""``GET /api/config``, ``PATCH /api/config`` (all-or-nothing), ``GET /api/config/schema``."""

from __future__ import annotations

import json
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse

from pipeline.config import Config, ConfigError, apply_patch, public_dump, save_config, strip_mask
from server.security import can_write, unauthorized

router = APIRouter(prefix="/api/config", tags=["config"])


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a valid number")


def _error(status: int, loc: str, msg: str, kind: str) -> JSONResponse:
    return JSONResponse(status_code=status, content={"detail": [{"loc": loc, "msg": msg, "type": kind}]})


@router.get("", summary="The whole running configuration (the token masked)")
async def get_config(request: Request) -> dict[str, Any]:
    return public_dump(request.app.state.graph.config)


@router.get("/schema", summary="JSON schema of the configuration (for forms)")
async def get_schema() -> dict[str, Any]:
    return Config.model_json_schema()


@router.patch(
    "",
    summary="Deep-merge a partial configuration; applied from the next frame",
    description="The body is merged into the running configuration and the result is validated as a "
    "whole. On any invalid or unknown field: 422 with each field path and reason, and the running "
    "configuration is unchanged. With `persist=true` the new configuration is also written to the "
    "server's config file, atomically and keeping its comments; a failed write changes nothing.",
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"type": "object"},
                                              "example": {"skin": {"depth": {"far_m": 2.5}}}}},
        }
    },
    responses={400: {"description": "not JSON"}, 401: {"description": "token required"},
               409: {"description": "persist asked, no config file"}, 413: {"description": "body too large"},
               422: {"description": "invalid field(s): detail lists loc, msg, type"}},
)
async def patch_config(request: Request, persist: bool = False) -> Any:
    if not can_write(request):
        return unauthorized()
    limit = request.app.state.graph.config.server.max_body_bytes
    body = await request.body()
    if len(body) > limit:
        return _error(413, "(body)", f"body larger than {limit} bytes", "too_large")
    try:
        patch = json.loads(body, parse_constant=_reject_constant)
    except (ValueError, UnicodeDecodeError, RecursionError) as exc:
        return _error(400, "(body)", f"not valid JSON: {exc}", "json_invalid")
    graph = request.app.state.graph
    try:
        new = apply_patch(graph.config, strip_mask(patch))
    except ConfigError as exc:
        return JSONResponse(status_code=422, content={"detail": exc.errors})
    except RecursionError:
        return _error(422, "(root)", "patch nested too deeply", "too_deep")
    if persist:
        path = request.app.state.config_path
        if path is None:
            return _error(409, "(query)", "the server was started without a config file to persist to",
                          "no_config_file")
        try:
            save_config(new, path)
        except OSError as exc:
            return _error(500, "(file)", f"could not write {path}: {exc.strerror}; nothing was changed", "os_error")
    graph.set_config(new)
    return public_dump(new)

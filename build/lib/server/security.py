"""Who may do what: a bearer token for config changes (and, optionally, reads), an Origin check
on WebSockets, a request size limit, and no internals in error responses."""

from __future__ import annotations

import hmac
import logging
from typing import Any

from fastapi import FastAPI, Request, WebSocket
from fastapi.responses import JSONResponse
from starlette.middleware.base import BaseHTTPMiddleware, RequestResponseEndpoint
from starlette.responses import Response

log = logging.getLogger("handtrack.security")

READ_PATHS = ("/api/config", "/api/health", "/api/graph", "/api/config/schema", "/metrics")


def _token_ok(given: str | None, token: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


def bearer(request: Request) -> str | None:
    auth = request.headers.get("authorization", "")
    return auth[7:].strip() if auth.lower().startswith("bearer ") else None


def unauthorized() -> JSONResponse:
    return JSONResponse(status_code=401, headers={"WWW-Authenticate": "Bearer"},
                        content={"detail": [{"loc": "(header)", "msg": "missing or wrong bearer token",
                                             "type": "unauthorized"}]})


def can_write(request: Request) -> bool:
    token = request.app.state.graph.config.server.token
    return token is None or _token_ok(bearer(request), token)


class Guard(BaseHTTPMiddleware):
    """Size limit on every request; the token on protected reads."""

    async def dispatch(self, request: Request, call_next: RequestResponseEndpoint) -> Response:
        cfg = request.app.state.graph.config.server
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > cfg.max_body_bytes):
            return JSONResponse(status_code=413, content={"detail": [{"loc": "(body)", "type": "too_large",
                                                                      "msg": f"body over {cfg.max_body_bytes} bytes"}]})
        if (cfg.token and cfg.protect_reads and request.method == "GET" and request.url.path in READ_PATHS
                and not _token_ok(bearer(request), cfg.token)):
            return unauthorized()
        return await call_next(request)


def install(app: FastAPI) -> None:
    app.add_middleware(Guard)

    @app.exception_handler(Exception)
    async def internal(request: Request, exc: Exception) -> JSONResponse:  # no stack trace to the client
        log.exception("error serving %s %s", request.method, request.url.path)
        return JSONResponse(status_code=500, content={"detail": [{"loc": "(server)", "msg": "internal error",
                                                                  "type": "internal"}]})


async def admit(ws: WebSocket) -> bool:
    """Refuse (HTTP 403 at the handshake) a browser from a foreign origin, or a missing token when
    reads are protected. Non-browser clients send no Origin and are let in."""
    cfg = ws.app.state.graph.config.server
    origin = ws.headers.get("origin")
    if origin is not None:
        host = ws.headers.get("host", "")
        same = origin.split("://", 1)[-1].rstrip("/") == host
        if not same and origin.rstrip("/") not in {o.rstrip("/") for o in cfg.allowed_origins}:
            log.warning("refused WebSocket %s from origin %s", ws.url.path, origin)
            await ws.close(code=1008)
            return False
    if cfg.token and cfg.protect_reads and not _token_ok(ws.query_params.get("token"), cfg.token):
        await ws.close(code=1008)
        return False
    return True


def mask_errors(errors: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Validation errors never echo a token back."""
    return [{k: v for k, v in e.items() if k != "input"} for e in errors]

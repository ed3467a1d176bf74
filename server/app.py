"""``create_app(config, graph)``: the FastAPI application and the lifespan that runs the graph."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from importlib import resources
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from fastapi_offline import FastAPIOffline

from pipeline.config import Config
from pipeline.fusegraph import FuseGraph
from pipeline.graph import TrackingGraph, build_graph
from server import security
from server.routes import calibration as calibration_routes
from server.routes import config as config_routes
from server.routes import health as health_routes
from server.routes import metrics as metrics_routes
from server.routes import rosbridge as rosbridge_routes
from server.routes import stream as stream_routes
from server.routes import view as view_routes
from server.zenoh_out import ZenohOutput

log = logging.getLogger("handtrack.server")


def web_dir() -> Path:
    return Path(str(resources.files("web")))


def create_app(config: Config, graph: TrackingGraph | FuseGraph | None = None,
               config_path: Path | None = None) -> FastAPI:
    """Build the app. The graph is built from ``config`` unless given (``handtrack fuse`` gives
    its fusion graph: the same API over its output); it runs with the app.
    ``config_path`` is where ``PATCH /api/config?persist=true`` writes."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        g: TrackingGraph | FuseGraph = graph if graph is not None else build_graph(config)
        app.state.graph = g
        await g.start()
        log.info("graph started: %s", ", ".join(s.name for s in g.stages))
        zen = asyncio.create_task(app.state.zenoh.run(app), name="zenoh")  # idles while zenoh is off
        try:
            yield
        finally:
            zen.cancel()
            await asyncio.gather(zen, return_exceptions=True)
            await g.stop()

    # The API pages (/docs, /redoc) from assets shipped in fastapi-offline, not a CDN: the robot's
    # network is often offline.
    app = FastAPIOffline(
        title="handtrack",
        summary="Real-time 3D hand tracking for robot hand-over: skeleton + skin branches, prox selector.",
        version="0.1.0",
        lifespan=lifespan,
    )
    app.include_router(config_routes.router)
    app.include_router(health_routes.router)
    app.include_router(metrics_routes.router)
    app.include_router(calibration_routes.router)
    app.include_router(stream_routes.router)
    app.include_router(view_routes.router)
    app.include_router(rosbridge_routes.router)
    app.state.roshub = rosbridge_routes.RosHub()
    app.state.zenoh = ZenohOutput()
    app.state.config_path = config_path
    security.install(app)
    static = web_dir()
    app.mount("/static", StaticFiles(directory=static), name="static")

    @app.get("/", include_in_schema=False)
    async def index() -> FileResponse:
        return FileResponse(static / "index.html")

    return app

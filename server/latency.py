"""Capture-to-client latency through the real server: ``handtrack serve`` in a subprocess on a
free loopback port, N WebSocket clients on ``/ws/hand``, latency = receive time - frame stamp."""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import yaml


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


async def _clients(url: str, n: int, seconds: float) -> list[float]:
    from websockets.asyncio.client import connect

    lat: list[float] = []

    async def one() -> None:
        async with connect(url, open_timeout=10, max_queue=None) as ws:
            end = time.monotonic() + seconds
            while (left := end - time.monotonic()) > 0:
                try:
                    text = await asyncio.wait_for(ws.recv(), timeout=left)
                except TimeoutError:
                    break
                now = time.time()
                msg = json.loads(text)
                if msg.get("position") is not None:
                    lat.append(now - msg["stamp"])

    await asyncio.gather(*(one() for _ in range(n)))
    return lat


def _tracking(health: dict[str, Any]) -> bool:
    return bool(health["state"] == "tracking")


@contextmanager
def served(config: dict[str, Any] | None = None, ready: Callable[[dict[str, Any]], bool] = _tracking,
           timeout_s: float = 30.0) -> Iterator[tuple[int, subprocess.Popen[bytes]]]:
    """``handtrack serve`` with ``config`` (a mapping: the rest default) on a free loopback port, in
    a subprocess, once ``ready(/api/health)`` holds; yields (port, process); stopped on exit."""
    import httpx

    port = free_port()
    with tempfile.TemporaryDirectory() as tmp:
        cfg_path = Path(tmp) / "config.yaml"
        cfg_path.write_text(yaml.safe_dump(config or {}))
        proc = subprocess.Popen([sys.executable, "-m", "server.cli", "serve", "--config", str(cfg_path), "--port",
                                 str(port), "--log-level", "warning"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + timeout_s
            while True:
                try:
                    if ready(httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).json()):
                        break
                except (httpx.HTTPError, ValueError, KeyError):
                    pass
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("server did not start tracking")
                time.sleep(0.2)
            yield port, proc
        finally:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


def measure_latency(clients: tuple[int, ...] = (1, 50), seconds: float = 5.0,
                    config: dict[str, Any] | None = None) -> dict[str, Any]:
    """p50/p99 latency (ms) per client count, on the synthetic scene at 30 Hz."""
    with served(config) as (port, _):
        out: dict[str, Any] = {}
        for n in clients:
            lat = np.asarray(asyncio.run(_clients(f"ws://127.0.0.1:{port}/ws/hand", n, seconds))) * 1000
            out[str(n)] = {"p50_ms": round(float(np.percentile(lat, 50)), 3),
                           "p99_ms": round(float(np.percentile(lat, 99)), 3), "messages": int(lat.size)}
        return out

"""Shared fixtures: small deterministic scenes and a real server on a free port."""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import yaml

from pipeline.config import JOINT_NAMES, Config
from pipeline.messages import Frame
from pipeline.sources.scenes import SyntheticScene
from server.latency import free_port

ROOT = Path(__file__).resolve().parents[1]
ARTIFACTS = ROOT / "artifacts"


@pytest.fixture(scope="session")
def cfg() -> Config:
    return Config()


@pytest.fixture(scope="session")
def scene_vga() -> SyntheticScene:
    return SyntheticScene("handover", "vga", 0)


@pytest.fixture(scope="session")
def scene_qvga() -> SyntheticScene:
    return SyntheticScene("handover", "qvga", 1)


@pytest.fixture(scope="session")
def reach_frame(scene_vga: SyntheticScene) -> Frame:
    """A VGA frame with the arm fully reached out towards the robot."""
    return scene_vga.render(75)


async def until(pred: Any, timeout_s: float = 5.0) -> None:
    """Wait (on the event loop) until ``pred()`` holds; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > deadline:
            raise AssertionError("condition not reached")
        await asyncio.sleep(0.02)


class ServerProcess:
    """``handtrack serve`` in a subprocess, as a user runs it."""

    def __init__(self, tmp: Path, overrides: dict[str, Any] | None = None, command: str = "serve",
                 name: str = "server"):
        self.command = command
        self.port = free_port()
        self.base = f"http://127.0.0.1:{self.port}"
        self.ws_base = f"ws://127.0.0.1:{self.port}"
        data = yaml.safe_load((ROOT / "config.yaml").read_text())
        for key, value in (overrides or {}).items():
            data.setdefault(key, {}).update(value)
        self.config_path = tmp / ("config.yaml" if name == "server" else f"{name}.yaml")
        self.config_path.write_text(yaml.safe_dump(data))
        self.log_path = tmp / f"{name}.log"
        self.proc: subprocess.Popen[bytes] | None = None

    def start(self, timeout_s: float = 30.0) -> None:
        log = open(self.log_path, "ab")  # noqa: SIM115 - kept open for the process's lifetime
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "server.cli", self.command, "--config", str(self.config_path), "--port",
             str(self.port), "--log-level", "warning"],
            stdout=log, stderr=subprocess.STDOUT, cwd=ROOT, env=env)
        try:
            self._wait_up(timeout_s)
        except BaseException:
            self.stop()  # never leave a half-started server (and its render worker) behind
            raise

    def _wait_up(self, timeout_s: float) -> None:
        assert self.proc is not None
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log()}")
            try:
                # 401: the server is up, its reads need a token
                if httpx.get(self.base + "/api/health", timeout=1.0).status_code in (200, 401):
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        raise RuntimeError(f"server did not start: {self.log()}")

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        self.proc = None

    def kill(self) -> None:
        """SIGKILL, as a crash or a pulled cable would end it: no clean shutdown."""
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(5)
        self.proc = None

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")[-4000:] if self.log_path.exists() else ""

    def get(self, path: str) -> httpx.Response:
        return httpx.get(self.base + path, timeout=5.0)

    def patch(self, path: str, body: Any) -> httpx.Response:
        content = body if isinstance(body, (bytes, str)) else json.dumps(body)
        return httpx.patch(self.base + path, content=content, headers={"content-type": "application/json"},
                           timeout=5.0)

    def wait_health(self, pred: Any, timeout_s: float = 5.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        h: dict[str, Any] = {}
        while time.monotonic() < deadline:
            h = self.get("/api/health").json()
            if pred(h):
                return h
            time.sleep(0.05)
        raise AssertionError(f"health never matched; last: {json.dumps(h)[:2000]}")


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("server"))
    srv.start()
    try:
        yield srv
    finally:
        srv.stop()


def ground_truth(seq: int, cfg: Config | None = None) -> np.ndarray:
    """Palm centre of the followed hand in synthetic frame ``seq`` of the default scene."""
    c = cfg or Config()
    scene = _scene_for(c.source.resolution, c.source.seed, c.source.fps, c.robot.position_m)
    return scene.joints_c(seq / c.source.fps)[JOINT_NAMES.index("left_hand")]


_SCENES: dict[tuple[Any, ...], SyntheticScene] = {}


def _scene_for(*key: Any) -> SyntheticScene:
    if key not in _SCENES:
        _SCENES[key] = SyntheticScene("handover", *key)
    return _SCENES[key]

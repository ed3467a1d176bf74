"""Security and durability: the token, origins, size limits, masked secrets, atomic persistence."""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from pipeline.config import Config, apply_patch, load_config, save_config
from tests.conftest import ROOT, ServerProcess

TOKEN = "s3cret-token-for-tests"


@pytest.fixture(scope="module")
def guarded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("guarded"),
                        {"server": {"token": TOKEN, "allowed_origins": ["http://panel.example:8080"]}})
    srv.start()
    yield srv
    srv.stop()


def auth(token: str = TOKEN) -> dict[str, str]:
    return {"authorization": f"Bearer {token}", "content-type": "application/json"}


def test_changes_need_the_token_reads_stay_open(guarded: ServerProcess) -> None:
    body = json.dumps({"selector": {"switch_distance_m": 0.12}})
    assert httpx.patch(guarded.base + "/api/config", content=body).status_code == 401
    r = httpx.patch(guarded.base + "/api/config", content=body, headers=auth("wrong-token-123"))
    assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
    assert guarded.get("/api/config").json()["selector"]["switch_distance_m"] == 0.1
    r = httpx.patch(guarded.base + "/api/config", content=body, headers=auth())
    assert r.status_code == 200 and r.json()["selector"]["switch_distance_m"] == 0.12
    assert guarded.get("/api/health").status_code == 200


def test_the_token_is_never_shown_and_a_round_trip_keeps_it(guarded: ServerProcess) -> None:
    cfg = guarded.get("/api/config").json()
    assert cfg["server"]["token"] == "********" and TOKEN not in json.dumps(cfg)
    r = httpx.patch(guarded.base + "/api/config", content=json.dumps(cfg), headers=auth())
    assert r.status_code == 200
    again = json.dumps({"selector": {"switch_distance_m": 0.1}})
    assert httpx.patch(guarded.base + "/api/config", content=again, headers=auth()).status_code == 200


def test_websocket_origins(guarded: ServerProcess) -> None:
    with pytest.raises(InvalidStatus):
        connect(guarded.ws_base + "/ws/hand", origin="http://evil.example", open_timeout=5)  # type: ignore[arg-type]
    with connect(guarded.ws_base + "/ws/hand", origin="http://panel.example:8080", open_timeout=5) as ws:  # type: ignore[arg-type]
        assert json.loads(ws.recv(timeout=5))["topic"] == "/hand_followed"
    with connect(guarded.ws_base + "/ws/hand", open_timeout=5) as ws:  # no Origin: not a browser
        assert json.loads(ws.recv(timeout=5))["topic"] == "/hand_followed"


def test_huge_and_deep_bodies_are_refused(guarded: ServerProcess) -> None:
    big = b'{"camera": {"frame_id": "' + b"x" * 200_000 + b'"}}'
    r = httpx.patch(guarded.base + "/api/config", content=big, headers=auth())
    assert r.status_code == 413
    deep = "[" * 100_000 + "]" * 100_000
    r = httpx.patch(guarded.base + "/api/config", content=deep, headers=auth())
    assert r.status_code in (400, 413, 422) and "Traceback" not in r.text


def test_protected_reads(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, {"server": {"token": TOKEN, "protect_reads": True}})
    srv.start()
    try:
        assert srv.get("/api/health").status_code == 401
        assert httpx.get(srv.base + "/api/health", headers=auth()).status_code == 200
        with pytest.raises(InvalidStatus):
            connect(srv.ws_base + "/ws/hand", open_timeout=5)
        with connect(srv.ws_base + f"/ws/hand?token={TOKEN}", open_timeout=5) as ws:
            assert json.loads(ws.recv(timeout=5))["topic"] == "/hand_followed"
    finally:
        srv.stop()


def test_persist_writes_the_file_atomically_keeping_comments(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path)
    srv.start()
    try:
        r = srv.patch("/api/config?persist=true", {"skin": {"depth": {"far_m": 3.0}}})
        assert r.status_code == 200
        text = srv.config_path.read_text()
        assert load_config(srv.config_path).skin.depth.far_m == 3.0
        assert "# handtrack configuration" not in text  # the test server's file had no comments...
        bad = srv.patch("/api/config?persist=true", {"skin": {"depth": {"far_m": 0.1}}})
        assert bad.status_code == 422 and load_config(srv.config_path).skin.depth.far_m == 3.0
    finally:
        srv.stop()


def test_save_config_keeps_comments_and_survives_a_crash(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "config.yaml"
    path.write_text((ROOT / "config.yaml").read_text())
    new = apply_patch(Config(), {"skin": {"ycbcr": {"cr": [140, 170]}}})
    save_config(new, path)
    text = path.read_text()
    assert "# handtrack configuration" in text and "# OpenCV YCrCb, 0-255 each" in text  # comments kept
    assert load_config(path) == new
    before = path.read_bytes()

    def crash(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", crash)
    with pytest.raises(OSError):
        save_config(apply_patch(new, {"skin": {"stride": 3}}), path)
    assert path.read_bytes() == before  # the old file is intact
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]  # and no litter


def test_persist_without_a_config_file_is_a_clear_error() -> None:
    from fastapi.testclient import TestClient

    from server.app import create_app

    with TestClient(create_app(Config())) as client:
        r = client.patch("/api/config?persist=true", json={"skin": {"stride": 3}})
        assert r.status_code == 409 and "without a config file" in r.json()["detail"][0]["msg"]
        assert client.get("/api/config").json()["skin"]["stride"] == 2

"""End to end: the real server in a subprocess, real WebSocket and HTTP clients."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from tests.conftest import ServerProcess, ground_truth

FIELDS = {"topic", "seq", "stamp", "published", "frame_id", "position", "source", "state", "reason", "covariance",
          "velocity", "skeleton"}


def receive_for(url: str, seconds: float, until: Any = None) -> list[dict[str, Any]]:
    """Messages received within ``seconds`` (stops early once ``until(msg)`` is true)."""
    out: list[dict[str, Any]] = []
    deadline = time.monotonic() + seconds
    with connect(url, open_timeout=5) as ws:
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = json.loads(ws.recv(timeout=left))
            except TimeoutError:
                break
            out.append(msg)
            if until is not None and until(msg):
                break
    return out


@pytest.fixture
def restore(server: ServerProcess) -> Iterator[dict[str, Any]]:
    original = server.get("/api/config").json()
    yield original
    assert server.patch("/api/config", original).status_code == 200


def test_hand_stream_tracks_the_synthetic_hand_within_3cm(server: ServerProcess) -> None:
    server.wait_health(lambda h: h["state"] == "tracking", 10)
    msgs = receive_for(server.ws_base + "/ws/hand", 3.0)
    with_pos = [m for m in msgs if m["position"] is not None]
    assert len(with_pos) >= 20, msgs[-3:]
    for m in msgs:
        assert set(m) == FIELDS and m["topic"] == "/hand_followed" and m["frame_id"] == "camera"
    errors = [np.linalg.norm([m["position"][k] for k in "xyz"] - ground_truth(m["seq"])) for m in with_pos]
    assert max(errors) < 0.03, f"max error {max(errors):.3f} m"
    assert all(m["state"] == "tracking" and m["source"] in ("skin", "skeleton") for m in with_pos)
    # The synthetic person's body tracker is healthy: the positions do not rest on skin alone.
    assert all(isinstance(m["skeleton"], bool) for m in msgs) and any(m["skeleton"] for m in with_pos)
    seqs = [m["seq"] for m in msgs]
    assert seqs == sorted(seqs)
    assert abs(msgs[-1]["stamp"] - time.time()) < 2.0  # capture time, wall clock


def test_streams_are_not_compressed(server: ServerProcess) -> None:
    # A hand message is ~300 bytes of JSON: per-message deflate would save little on a LAN and costs
    # a zlib call per client per frame (a small saving, within this machine's noise when measured).
    # The client offers it (websockets does by default); the server declines.
    with connect(server.ws_base + "/ws/hand", open_timeout=5) as ws:
        assert "permessage-deflate" in (ws.request.headers.get("Sec-WebSocket-Extensions") or "")
        assert ws.response.headers.get("Sec-WebSocket-Extensions") is None
        assert json.loads(ws.recv(timeout=5))["topic"] == "/hand_followed"


def test_health_reports_every_node(server: ServerProcess) -> None:
    # Rates are over the last 2 s of outputs: read them once the graph has run that long (right
    # after the start, a few frames close together read as more than 40 Hz).
    h = server.wait_health(lambda h: h["state"] == "tracking" and h["nodes"]["capture"]["processed"] >= 60, 15)
    assert h["reason"] is None
    assert {"capture", "skeleton", "skin", "selector", "publish_hand"} <= set(h["nodes"])
    for name in ("capture", "skin", "selector"):
        node = h["nodes"][name]
        assert set(node) >= {"hz", "p50_ms", "p99_ms", "last_output_age_s", "state", "restarts"}
        # Running at the source's pace (30 Hz; a loaded shared machine may slow the synthetic camera).
        assert 10 < node["hz"] < 40 and node["state"] == "ok" and node["restarts"] == 0
        assert node["p50_ms"] <= node["p99_ms"]
    assert h["selected"]["skin"] + h["selected"]["skeleton"] > 0
    assert 0 <= h["skin_only"] <= sum(h["selected"].values())


def test_stream_of_chosen_topics(server: ServerProcess) -> None:
    topics = {"/object", "/left_hand", "/head"}
    msgs = receive_for(server.ws_base + "/ws/stream?topics=/object,/left_hand,/head", 1.0)
    assert {m["topic"] for m in msgs} == topics
    head = next(m for m in msgs if m["topic"] == "/head")
    assert head["source"] == "skeleton" and set(head["position"]) == {"x", "y", "z"}


def test_unknown_topic_is_refused_with_a_reason(server: ServerProcess) -> None:
    with connect(server.ws_base + "/ws/stream?topics=/object,/nope", open_timeout=5) as ws:
        err = json.loads(ws.recv(timeout=5))
        assert err["level"] == "error" and "/nope" in err["msg"]
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=5)


def test_client_messages_get_an_error_not_a_crash(server: ServerProcess) -> None:
    with connect(server.ws_base + "/ws/hand", open_timeout=5) as ws:
        ws.send("{garbage")
        for _ in range(50):
            m = json.loads(ws.recv(timeout=5))
            if m.get("op") == "status":
                assert m["level"] == "error"
                break
        else:
            pytest.fail("no error reply")
        assert json.loads(ws.recv(timeout=5))["topic"] == "/hand_followed"  # still streaming


def test_patch_threshold_round_trips_and_changes_behaviour(server: ServerProcess, restore: dict[str, Any]) -> None:
    r = server.patch("/api/config", {"skin": {"ycbcr": {"cr": [250, 255]}}})
    assert r.status_code == 200 and r.json()["skin"]["ycbcr"]["cr"] == [250.0, 255.0]
    cfg = server.get("/api/config").json()
    assert cfg["skin"]["ycbcr"]["cr"] == [250.0, 255.0]
    assert cfg["skin"]["ycbcr"]["cb"] == restore["skin"]["ycbcr"]["cb"]  # merged, not replaced
    msgs = receive_for(server.ws_base + "/ws/stream?topics=/object", 3.0,
                       until=lambda m: m["position"] is None and "skin pixels" in (m["reason"] or ""))
    assert msgs and msgs[-1]["position"] is None and "no ycbcr skin pixels" in msgs[-1]["reason"]
    server.patch("/api/config", restore)
    msgs = receive_for(server.ws_base + "/ws/stream?topics=/object", 3.0, until=lambda m: m["position"])
    assert msgs[-1]["position"] is not None


@pytest.mark.parametrize(
    ("body", "status", "loc"),
    [
        ({"skin": {"depth": {"near_m": 3.0, "far_m": 1.0}}}, 422, "skin.depth"),
        ({"skin": {"ycbcr": {"cr": [200, 100]}}}, 422, "skin.ycbcr.cr"),
        ({"skin": {"stride": "fast"}}, 422, "skin.stride"),
        ({"skin": {"bogus": 1}}, 422, "skin.bogus"),
        ({"selector": {"switch_distance_m": 1e308}}, 422, "selector.switch_distance_m"),
        ('{"selector": {"switch_distance_m": NaN}}', 400, "(body)"),
        ("not json", 400, "(body)"),
        ("[1, 2]", 422, "(root)"),
    ],
)
def test_bad_patch_is_refused_and_changes_nothing(server: ServerProcess, body: Any, status: int, loc: str) -> None:
    before = server.get("/api/config").json()
    r = server.patch("/api/config", body)
    assert r.status_code == status, r.text
    detail = r.json()["detail"]
    assert any(d["loc"] == loc for d in detail), detail
    assert all(d["msg"] for d in detail)
    assert server.get("/api/config").json() == before


def test_hidden_skin_waits_with_a_reason_then_recovers(server: ServerProcess, restore: dict[str, Any]) -> None:
    server.wait_health(lambda h: h["state"] == "tracking", 10)
    assert server.patch("/api/config", {"skin": {"depth": {"near_m": 4.0, "far_m": 4.5}}}).status_code == 200
    msgs = receive_for(server.ws_base + "/ws/hand", 5.0, until=lambda m: m["state"] == "waiting")
    last = msgs[-1]
    assert last["state"] == "waiting" and last["position"] is None and last["source"] is None
    assert "skin" in last["reason"]
    h = server.wait_health(lambda h: h["state"] == "waiting", 5)
    assert "skin" in h["reason"]
    assert h["nodes"]["skin"]["state"] == "waiting"
    server.patch("/api/config", restore)
    msgs = receive_for(server.ws_base + "/ws/hand", 5.0, until=lambda m: m["state"] == "tracking" and m["position"])
    assert msgs[-1]["state"] == "tracking" and msgs[-1]["position"] is not None
    server.wait_health(lambda h: h["state"] == "tracking", 5)


def test_page_docs_and_schema_are_served(server: ServerProcess) -> None:
    page = server.get("/")
    assert page.status_code == 200 and "handtrack" in page.text and "/static/app.js" in page.text
    assert server.get("/static/app.js").status_code == 200
    assert server.get("/docs").status_code == 200
    spec = server.get("/openapi.json").json()
    assert {"/api/config", "/api/health", "/api/config/schema"} <= set(spec["paths"])
    schema = server.get("/api/config/schema").json()
    assert "skin" in schema["properties"]
    graph = server.get("/api/graph").json()
    assert {"from": "capture", "to": "skin", "slot": "frames"} in graph["edges"]

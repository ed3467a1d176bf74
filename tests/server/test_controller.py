"""Controller-grade output through the real server: prediction at a rate, many clients, rosbridge."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from websockets.asyncio.client import connect as aconnect
from websockets.sync.client import connect

from pipeline.config import JOINT_NAMES, Config
from pipeline.sources.scenes import SyntheticScene
from tests.conftest import ServerProcess

LEFT = JOINT_NAMES.index("left_hand")


@pytest.fixture(scope="module")
def fast_timeout_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("ctl"), {"server": {"client_timeout_s": 1.0}})
    srv.start()
    srv.wait_health(lambda h: h["state"] == "tracking", 15)
    yield srv
    srv.stop()


def true_hand_at(scene: SyntheticScene, seq: int, stamp: float, t: float, pace: float = 1.0) -> np.ndarray:
    """The true palm centre at wall time ``t``, from frame ``seq`` captured at ``stamp``. ``pace`` is
    scene seconds per wall second: 1 when the synthetic camera keeps 30 Hz, less when a loaded
    machine makes it fall behind (the scene then moves slower in wall time)."""
    return scene.joints_c(seq / 30.0 + (t - stamp) * pace)[LEFT]


def test_prediction_at_500_hz_tracks_the_true_hand(fast_timeout_server: ServerProcess) -> None:
    srv = fast_timeout_server
    scene = SyntheticScene("handover", "vga", 0)
    msgs = []
    with connect(srv.ws_base + "/ws/hand?rate=500", open_timeout=5) as ws:
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2.0:
            msgs.append((json.loads(ws.recv(timeout=2)), time.time()))
    predicted = [m for m, _ in msgs if m["source"] == "predicted"]
    real = [m for m, _ in msgs if m["source"] != "predicted"]
    rate = len(msgs) / 2.0
    # Up to 500 a second, never more; a loaded 2-core machine (the synthetic renderer alone takes half
    # a core) loses ticks: 300-420 measured here on a slow day. What is checked is that predictions
    # come many times a frame; the rate itself is the benchmark's to measure.
    assert 250 <= rate <= 560, rate
    steps = np.diff([m["seq"] for m in real])
    assert len(real) >= 20 and np.mean(steps == 1) > 0.95  # and every frame too, in between
    stamps = {m["seq"]: m["stamp"] for m in real}
    seqs = sorted(stamps)
    pace = (seqs[-1] - seqs[0]) / 30.0 / (stamps[seqs[-1]] - stamps[seqs[0]])
    errs = []
    for m in predicted:
        assert 0 <= m["horizon_s"] <= Config().predict.max_horizon_s
        if m["seq"] in stamps:
            p = np.array([m["position"][k] for k in "xyz"])
            errs.append(np.linalg.norm(p - true_hand_at(scene, m["seq"], stamps[m["seq"]], m["stamp"], pace)))
    errs_a = np.array(errs)
    print(f"prediction error vs truth at publish time: median {np.median(errs_a) * 100:.2f} cm, "
          f"p95 {np.percentile(errs_a, 95) * 100:.2f} cm over {len(errs)} predictions")
    assert np.median(errs_a) < 0.02 and np.percentile(errs_a, 95) < 0.04, (np.median(errs_a), pace, rate)
    cov = [np.array(m["covariance"]).reshape(3, 3) for m in predicted[:50]]
    assert all(np.all(np.linalg.eigvalsh(c) > 0) for c in cov)


def test_no_prediction_while_waiting(fast_timeout_server: ServerProcess) -> None:
    srv = fast_timeout_server
    original = srv.get("/api/config").json()
    try:
        srv.patch("/api/config", {"skin": {"depth": {"near_m": 4.0, "far_m": 4.5}}})
        srv.wait_health(lambda h: h["state"] == "waiting", 5)
        time.sleep(0.3)
        with connect(srv.ws_base + "/ws/hand?rate=200", open_timeout=5) as ws:
            got = []
            t0 = time.monotonic()
            while time.monotonic() - t0 < 1.0:
                got.append(json.loads(ws.recv(timeout=2)))
        assert got and all(m["source"] != "predicted" and m["position"] is None for m in got)
    finally:
        srv.patch("/api/config", original)


def test_bad_rate_is_refused(fast_timeout_server: ServerProcess) -> None:
    with connect(fast_timeout_server.ws_base + "/ws/hand?rate=5000", open_timeout=5) as ws:
        assert "rate must be" in json.loads(ws.recv(timeout=5))["msg"]


def test_fifty_clients_one_stuck_the_rest_get_every_frame(fast_timeout_server: ServerProcess) -> None:
    srv = fast_timeout_server
    results: dict[int, list[int]] = {}

    async def run() -> None:
        stuck = await aconnect(srv.ws_base + "/ws/hand", max_queue=1)  # never reads

        async def reader(i: int) -> None:
            async with aconnect(srv.ws_base + "/ws/hand") as ws:
                seqs = []
                t0 = time.monotonic()
                while time.monotonic() - t0 < 4.0:
                    seqs.append(json.loads(await asyncio.wait_for(ws.recv(), 2))["seq"])
                results[i] = seqs

        await asyncio.gather(*(reader(i) for i in range(49)))
        await stuck.close()

    asyncio.run(run())
    nodes = srv.get("/api/health").json()["nodes"]
    assert nodes["skin"]["hz"] > 0.9 * nodes["capture"]["hz"]  # the pipeline kept the source's rate
    for seqs in results.values():
        steps = np.diff(seqs)
        assert len(seqs) >= 40 and np.all(steps >= 1)
        assert np.mean(steps == 1) > 0.98  # every frame (a skipped frame is a drop)


def test_stuck_client_is_disconnected_after_the_timeout(fast_timeout_server: ServerProcess, tmp_path: Path) -> None:
    srv = fast_timeout_server
    base = srv.get("/api/health").json()["clients"]["clients"]
    # A raw socket that completes the handshake and then never reads, never answers a ping.
    import socket

    s = socket.create_connection(("127.0.0.1", srv.port))
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.sendall(b"GET /ws/hand HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
              b"Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n")
    try:
        srv.wait_health(lambda h: h["clients"]["clients"] == base + 1, 5)
        srv.wait_health(lambda h: h["clients"]["clients"] == base, 8)  # dropped: no pong
    finally:
        s.close()


def test_rosbridge_with_a_real_client_library(fast_timeout_server: ServerProcess) -> None:
    import roslibpy

    srv = fast_timeout_server
    ros = roslibpy.Ros(host=f"ws://127.0.0.1:{srv.port}/rosbridge", port=None)  # a full URL: our path
    got: dict[str, list[Any]] = {"/hand_followed": [], "/tf": [], "/head": [], "throttled": []}
    lock = threading.Lock()

    def keep(key: str):
        def cb(m: Any) -> None:
            with lock:
                got[key].append((time.monotonic(), m))
        return cb

    ros.run(timeout=10)
    try:
        assert ros.is_connected
        hand = roslibpy.Topic(ros, "/hand_followed", "geometry_msgs/PointStamped")
        hand.subscribe(keep("/hand_followed"))
        tf = roslibpy.Topic(ros, "/tf", "tf2_msgs/TFMessage")
        tf.subscribe(keep("/tf"))
        slow = roslibpy.Topic(ros, "/head", "geometry_msgs/PointStamped", throttle_rate=250, queue_length=1)
        slow.subscribe(keep("/head"))
        time.sleep(3.0)
        hand.unsubscribe()
        time.sleep(0.3)
        with lock:
            n_after = len(got["/hand_followed"])
        time.sleep(0.5)
        with lock:
            assert len(got["/hand_followed"]) == n_after  # unsubscribe honoured
            hands, tfs, heads = list(got["/hand_followed"]), list(got["/tf"]), list(got["/head"])
        hz = srv.get("/api/health").json()["nodes"]["selector"]["hz"]
    finally:
        ros.close()
    # Nearly every pose of the 3 s (the synthetic scene's rate is the machine's: 17-30 Hz seen).
    assert hz > 5 and len(hands) >= 0.7 * 3.0 * hz, (len(hands), hz)
    m = hands[-1][1]
    # geometry_msgs/PointStamped (ROS 1): header {seq, stamp {secs, nsecs}, frame_id}, point {x, y, z}
    assert set(m) == {"header", "point"} and set(m["point"]) == {"x", "y", "z"}
    assert set(m["header"]) == {"seq", "stamp", "frame_id"} and set(m["header"]["stamp"]) == {"secs", "nsecs"}
    assert m["header"]["frame_id"] == "camera" and 0 <= m["header"]["stamp"]["nsecs"] < 10**9
    assert isinstance(m["header"]["stamp"]["secs"], int)
    # tf2_msgs/TFMessage: transforms[] of geometry_msgs/TransformStamped
    frames = {t["child_frame_id"] for t in tfs[-1][1]["transforms"]}
    assert {"hand_followed", "object", "head", "left_hand", "camera"} <= frames
    base = [t for t in tfs[-1][1]["transforms"] if t["child_frame_id"] == "camera"]
    assert base and base[0]["header"]["frame_id"] == "base_link"  # robot base -> camera, then the hands
    t0 = tfs[-1][1]["transforms"][0]
    assert set(t0) == {"header", "child_frame_id", "transform"}
    assert set(t0["transform"]) == {"translation", "rotation"} and t0["transform"]["rotation"]["w"] == 1.0
    # throttle_rate=250 ms: about 4 per second instead of 30
    span = heads[-1][0] - heads[0][0]
    assert len(heads) >= 8 and (len(heads) - 1) / span < 6


def test_rosapi_discovery_with_roslibpy(fast_timeout_server: ServerProcess) -> None:
    import roslibpy

    ros = roslibpy.Ros(host=f"ws://127.0.0.1:{fast_timeout_server.port}/rosbridge", port=None)
    ros.run(timeout=10)
    try:
        topics = ros.get_topics()
        assert {"/hand_followed", "/object", "/tf", "/head", "/left_hand"} <= set(topics)
        assert ros.get_topic_type("/hand_followed") == "geometry_msgs/PointStamped"
        assert ros.get_topic_type("/tf") == "tf2_msgs/TFMessage"
        assert set(ros.get_topics_for_type("tf2_msgs/TFMessage")) == {"/tf"}
        assert "/rosapi/topics" in ros.get_services()
        now = ros.get_time()
        assert abs(now["secs"] + now["nsecs"] / 1e9 - time.time()) < 5
        raw = roslibpy.Service(ros, "/rosapi/topics_and_raw_types", "rosapi/TopicsAndRawTypes")
        res = raw.call(roslibpy.ServiceRequest(), timeout=5)
        defs = dict(zip(res["topics"], res["typedefs_full_text"], strict=True))
        assert defs["/hand_followed"].startswith("Header header\nPoint point")
        assert "MSG: std_msgs/Header" in defs["/hand_followed"] and "float64 z" in defs["/hand_followed"]
        assert "MSG: geometry_msgs/TransformStamped" in defs["/tf"]
        with pytest.raises(Exception, match="not served here"):
            roslibpy.Service(ros, "/no/such_service", "std_srvs/Empty").call(roslibpy.ServiceRequest(), timeout=5)
    finally:
        ros.close()


def test_rosapi_details_and_parameters_with_roslibpy(fast_timeout_server: ServerProcess) -> None:
    """What roslibpy's other rosapi calls get: typedefs, service and node details, and the running
    configuration as read-only parameters (a change goes through PATCH /api/config)."""
    import roslibpy

    srv = fast_timeout_server
    ros = roslibpy.Ros(host=f"ws://127.0.0.1:{srv.port}/rosbridge", port=None)
    ros.run(timeout=10)
    try:
        details = ros.get_message_details("geometry_msgs/PointStamped")
        types = [d["type"] for d in details["typedefs"]]
        assert types[0] == "geometry_msgs/PointStamped" and {"std_msgs/Header", "geometry_msgs/Point"} <= set(types)
        point = next(d for d in details["typedefs"] if d["type"] == "geometry_msgs/Point")
        assert point["fieldnames"] == ["x", "y", "z"] and point["fieldarraylen"] == [-1, -1, -1]
        with pytest.raises(Exception, match="not known here"):
            ros.get_message_details("std_msgs/Strange")
        assert ros.get_service_type("/rosapi/topics") == "rosapi/Topics"
        assert ros.get_service_type("/no/such") == ""
        assert "/rosapi/get_param" in ros.get_services_for_type("rosapi/GetParam")
        node = ros.get_node_details("/handtrack")
        assert "/hand_followed" in node["publishing"] and "/rosapi/message_details" in node["services"]
        servers: list[Any] = []
        done = threading.Event()
        ros.get_action_servers(lambda r: (servers.append(r), done.set()))  # roslibpy has no blocking form
        assert done.wait(5) and servers[0]["action_servers"] == []
        names = ros.get_params()
        assert "/handtrack/hand/gate_m" in names and "/handtrack/server/token" in names
        gate = roslibpy.Param(ros, "/handtrack/hand/gate_m")
        before = srv.get("/api/config").json()["hand"]["gate_m"]
        assert gate.get(timeout=5) == before
        assert roslibpy.Param(ros, "/handtrack/hand").get(timeout=5)["gate_m"] == before  # a namespace
        assert roslibpy.Param(ros, "/handtrack/no/such").get(timeout=5) is None
        with pytest.raises(Exception, match="read-only"):
            gate.set(0.5, timeout=5)
        assert srv.get("/api/config").json()["hand"]["gate_m"] == before  # refused: nothing changed
        # ... and a change made the operators' way is what the parameter then says.
        assert srv.patch("/api/config", {"hand": {"gate_m": before + 0.01}}).status_code == 200
        assert gate.get(timeout=5) == pytest.approx(before + 0.01)
        assert srv.patch("/api/config", {"hand": {"gate_m": before}}).status_code == 200
    finally:
        ros.close()


def test_unknown_service_gets_a_service_response_not_silence(fast_timeout_server: ServerProcess) -> None:
    with connect(fast_timeout_server.ws_base + "/rosbridge", open_timeout=5) as ws:
        ws.send(json.dumps({"op": "call_service", "id": "c1", "service": "/rosapi/params", "args": {}}))
        reply = json.loads(ws.recv(timeout=5))
        assert reply["op"] == "service_response" and reply["id"] == "c1" and reply["result"] is False
        assert "not served here" in reply["values"]


def test_rosbridge_errors_are_status_messages(fast_timeout_server: ServerProcess) -> None:
    with connect(fast_timeout_server.ws_base + "/rosbridge", open_timeout=5) as ws:
        for bad, expect in [("{nope", "not JSON"), ('{"op": "fly"}', "unsupported op"),
                            ('{"op": "subscribe", "topic": "/nope", "id": "a"}', "unknown topic"),
                            ('{"op": "subscribe", "topic": "/hand_followed", "type": "std_msgs/String"}', "not"),
                            ('{"op": "publish", "topic": "/x", "msg": {}}', "advertise /x first"),
                            ('{"op": "subscribe"}', "'topic'")]:
            ws.send(bad)
            reply = json.loads(ws.recv(timeout=5))
            assert reply["op"] == "status" and expect in reply["msg"], (bad, reply)
        # advertise + publish relays to another session's subscriber
        with connect(fast_timeout_server.ws_base + "/rosbridge", open_timeout=5) as other:
            ws.send(json.dumps({"op": "advertise", "topic": "/cmd", "type": "std_msgs/String"}))
            other.send(json.dumps({"op": "subscribe", "topic": "/cmd", "id": "s1"}))
            time.sleep(0.2)
            ws.send(json.dumps({"op": "publish", "topic": "/cmd", "msg": {"data": "hi"}}))
            out = json.loads(other.recv(timeout=5))
            assert out == {"op": "publish", "topic": "/cmd", "msg": {"data": "hi"}}
        # ... also when the subscriber comes first: with its type it waits (told so) for the publisher
        with connect(fast_timeout_server.ws_base + "/rosbridge", open_timeout=5) as early:
            early.send(json.dumps({"op": "subscribe", "topic": "/later", "type": "std_msgs/String", "id": "s2"}))
            told = json.loads(early.recv(timeout=5))
            assert told["op"] == "status" and told["level"] == "warning" and "waiting" in told["msg"]
            ws.send(json.dumps({"op": "advertise", "topic": "/later", "type": "std_msgs/String"}))
            time.sleep(0.2)
            ws.send(json.dumps({"op": "publish", "topic": "/later", "msg": {"data": "late"}}))
            out = json.loads(early.recv(timeout=5))
            assert out == {"op": "publish", "topic": "/later", "msg": {"data": "late"}}

"""The live Foxglove WebSocket server (foxglove.enabled) of a real ``handtrack serve``, spoken to
with a plain client of the Foxglove WebSocket protocol: handshake, advertised channels, subscribe,
binary message frames that decode with the advertised protobuf schemas."""

from __future__ import annotations

import base64
import json
import struct
import time
from pathlib import Path

import numpy as np
from websockets.sync.client import connect

from tests.conftest import ServerProcess, free_port
from tests.pipeline.test_foxglove import message_class


def test_foxglove_server_advertises_and_streams_decodable_messages(tmp_path: Path) -> None:
    port = free_port()
    srv = ServerProcess(tmp_path, {"foxglove": {"enabled": True, "port": port}})
    srv.start()
    try:
        srv.wait_health(lambda h: h["state"] == "tracking", 20)
        deadline = time.monotonic() + 15
        while True:
            try:
                ws = connect(f"ws://127.0.0.1:{port}", open_timeout=2,
                             subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"])  # type: ignore[list-item]
                break
            except OSError:
                assert time.monotonic() < deadline, "the Foxglove server did not come up"
                time.sleep(0.2)
        with ws:
            assert ws.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
            channels: dict[str, dict] = {}
            info = None
            while len(channels) < 5:
                m = json.loads(ws.recv(timeout=10))
                if m["op"] == "serverInfo":
                    info = m
                elif m["op"] == "advertise":
                    channels.update({c["topic"]: c for c in m["channels"]})
            assert info is not None and info["name"] == "handtrack"
            assert {"/camera/image", "/camera/calibration", "/cloud", "/scene", "/tf"} <= set(channels)
            assert channels["/scene"]["schemaName"] == "foxglove.SceneUpdate"
            subs = {1: "/scene", 2: "/camera/image", 3: "/tf"}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": k, "channelId": channels[t]["id"]} for k, t in subs.items()]}))
            classes = {k: message_class(channels[t]["schemaName"], base64.b64decode(channels[t]["schema"]))
                       for k, t in subs.items()}
            got: dict[str, list] = {t: [] for t in subs.values()}
            end = time.monotonic() + 10
            while time.monotonic() < end and min(len(v) for v in got.values()) < 5:
                frame = ws.recv(timeout=5)
                if isinstance(frame, str):
                    continue
                op, sub_id, _ns = struct.unpack_from("<BIQ", frame)
                assert op == 1
                got[subs[sub_id]].append(classes[sub_id].FromString(frame[13:]))
        assert min(len(v) for v in got.values()) >= 5
        ents = {e.id for e in got["/scene"][-1].entities}
        assert {"skeleton", "candidates", "hand_followed"} <= ents
        assert got["/camera/image"][-1].format == "jpeg" and len(got["/camera/image"][-1].data) > 1000
        hand = next(e for e in got["/scene"][-1].entities if e.id == "hand_followed")
        if hand.spheres:
            p = hand.spheres[0].pose.position
            assert 0.3 < p.z < 4.0 and np.isfinite([p.x, p.y, p.z]).all()
        assert got["/tf"][-1].transforms[0].child_frame_id == "camera"
    finally:
        srv.stop()

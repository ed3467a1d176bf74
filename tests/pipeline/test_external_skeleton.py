"""The skeleton from a body tracker elsewhere: /tf over rosbridge (roslibpy), against a local
rosbridge-protocol server that the test starts and restarts (reconnection)."""

from __future__ import annotations

import asyncio
import json
import threading
import time
from typing import Any

import numpy as np
from websockets.asyncio.server import serve

from pipeline.config import JOINT_NAMES, Config, apply_patch
from pipeline.geometry import matrix_to_quat
from pipeline.graph import build_graph
from pipeline.sources.rosbag import OPTICAL_FROM_LINK
from tests.conftest import free_port, until

HEAD = JOINT_NAMES.index("head")
HEAD_IN_CAMERA = np.array([0.1, -0.3, 1.8])


def tf_message(t: float) -> dict[str, Any]:
    """What openni_tracker behind rosbridge_server publishes: joints under openni_depth_frame."""
    def tr(parent: str, child: str, p: np.ndarray, r: np.ndarray) -> dict[str, Any]:
        x, y, z, w = matrix_to_quat(r)
        secs = int(t)
        return {"header": {"seq": 0, "stamp": {"secs": secs, "nsecs": int((t - secs) * 1e9)}, "frame_id": parent},
                "child_frame_id": child,
                "transform": {"translation": {"x": p[0], "y": p[1], "z": p[2]},
                              "rotation": {"x": x, "y": y, "z": z, "w": w}}}

    link_from_optical = OPTICAL_FROM_LINK.T
    return {"transforms": [
        tr("/camera_link", "/camera_rgb_optical_frame", np.zeros(3), link_from_optical),
        tr("/camera_link", "/openni_depth_frame", np.zeros(3), np.eye(3)),
        tr("/openni_depth_frame", "/head_1", link_from_optical @ HEAD_IN_CAMERA, np.eye(3)),
    ]}


class FakeRosbridge:
    """A minimal rosbridge v2 server: answers a /tf subscription with tf at 30 Hz."""

    def __init__(self, port: int):
        self.port = port
        self.subscribed = threading.Event()
        self._stop: asyncio.Event | None = None
        self._thread: threading.Thread | None = None

    async def _handler(self, ws: Any) -> None:
        async for text in ws:
            msg = json.loads(text)
            if msg.get("op") == "subscribe" and msg.get("topic") == "/tf":
                self.subscribed.set()
                while True:
                    await ws.send(json.dumps({"op": "publish", "topic": "/tf", "msg": tf_message(time.time())}))
                    await asyncio.sleep(1 / 30)

    def start(self) -> None:
        ready = threading.Event()

        async def main() -> None:
            self._stop = asyncio.Event()
            async with serve(self._handler, "127.0.0.1", self.port):
                ready.set()
                await self._stop.wait()

        loop = asyncio.new_event_loop()
        self._loop = loop
        self._thread = threading.Thread(target=loop.run_until_complete, args=(main(),), daemon=True)
        self._thread.start()
        assert ready.wait(5)

    def stop(self) -> None:
        assert self._stop is not None and self._thread is not None
        self._loop.call_soon_threadsafe(self._stop.set)
        self._thread.join(5)
        self.subscribed.clear()


async def test_joints_come_from_the_external_tracker_and_survive_a_restart() -> None:
    port = free_port()
    bridge = FakeRosbridge(port)
    bridge.start()
    cfg = apply_patch(Config(), {"source": {"resolution": "qvga"},
                                 "skeleton": {"source": "rosbridge", "rosbridge_url": f"ws://127.0.0.1:{port}"}})
    g = build_graph(cfg)
    try:
        async with g:
            def head() -> np.ndarray | None:
                j = g.slots["joints"].value
                return None if j is None else j.positions_m[HEAD]

            await until(lambda: head() is not None and np.isfinite(head()).all(), 20)
            assert np.allclose(head(), HEAD_IN_CAMERA, atol=1e-6)  # composed into the optical frame
            bridge.stop()
            await until(lambda: head() is not None and not np.isfinite(head()).all(), 10)  # gone: NaN, not stale
            bridge.start()
            await until(lambda: head() is not None and np.isfinite(head()).all(), 30)  # reconnected
    finally:
        bridge.stop()

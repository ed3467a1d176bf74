"""``handtrack fuse`` on loopback: two real ``handtrack serve`` processes rendering one shared world
from two cameras, the fusion service, and a plain Zenoh subscriber. One camera's server is killed
in the middle: the fused stream goes on from the other; restarted, it rejoins by itself."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import websockets.sync.client
import yaml

from pipeline.config import FuseConfig
from tests.conftest import ROOT, ServerProcess, free_port
from tests.pipeline.sources.test_multicam import SIDE
from tests.server.test_zenoh import client

# The README's figure is 100 ms between fused positions through a camera's death. On CI's 2 shared
# cores, running two cameras' renderers, the fuser and this client, one scheduling hiccup can hold a
# message a few hundred ms: what must hold is that the fused track is never forgotten (no gap of
# ``fuse.track_timeout_s``) and that gaps over 100 ms stay rare.
GAP_LIMIT_S = FuseConfig().track_timeout_s
SLOW_GAP_S, SLOW_SHARE = 0.1, 0.05


# cam1 of this test stands at the person's left, where it sees the reaching hand all along (the
# documented cam1 stands behind them and loses the resting hand): failover, not occlusion, here.
SIDE_POSE = {"translation_m": list(SIDE[0]), "rotation_xyzw": list(SIDE[1])}


def camera(tmp: Path, name: str, endpoint: str) -> ServerProcess:
    data = yaml.safe_load((ROOT / "docs" / "multicam" / f"{name}.yaml").read_text())
    data["zenoh"]["connect"] = [endpoint]
    data["source"].update(resolution="qvga", scenario="handover")  # three servers share CI's two cores
    if name == "cam1":
        data["robot"]["base_from_camera"] = SIDE_POSE
    return ServerProcess(tmp, {k: v for k, v in data.items() if k != "server"}, name=name)


def rosbridge_points(port: int) -> list[dict[str, Any]]:
    import roslibpy

    ros = roslibpy.Ros(host=f"ws://127.0.0.1:{port}/rosbridge", port=None)
    got: list[dict[str, Any]] = []
    ros.run(timeout=10)
    try:
        topic = roslibpy.Topic(ros, "/hand_followed", "geometry_msgs/PointStamped")
        topic.subscribe(got.append)
        deadline = time.monotonic() + 5.0
        while len(got) < 5 and time.monotonic() < deadline:
            time.sleep(0.05)
        topic.unsubscribe()
    finally:
        ros.close()
    assert len(got) >= 5, got
    return got


def test_fused_stream_survives_a_camera_dying_and_takes_it_back(tmp_path: Path) -> None:
    ep = f"tcp/127.0.0.1:{free_port()}"
    fuse_cfg = yaml.safe_load((ROOT / "docs" / "multicam" / "fuse.yaml").read_text())
    fuse_cfg["zenoh"]["listen"] = [ep]
    fuse = ServerProcess(tmp_path, {k: v for k, v in fuse_cfg.items() if k != "server"}, command="fuse",
                         name="fuse")
    cams = {n: camera(tmp_path, n, ep) for n in ("cam0", "cam1")}
    got: list[tuple[float, dict[str, Any]]] = []
    lock = threading.Lock()

    def keep(sample: Any) -> None:
        with lock:
            got.append((time.monotonic(), json.loads(sample.payload.to_bytes())))

    def window(t0: float, t1: float) -> list[tuple[float, dict[str, Any]]]:
        with lock:
            return [(t, m) for t, m in got if t0 <= t < t1]

    fuse.start()
    try:
        for c in cams.values():
            c.start()
        session = client(ep)
        try:
            sub = session.declare_subscriber("handtrack/fused/hand_followed", keep)
            h = fuse.wait_health(lambda h: all(c["state"] == "contributing" for c in h["cameras"].values())
                                 and h["state"] == "tracking", 60)
            assert h["nodes"]["zenoh_in"]["errors"] == 0
            # The same WebSocket API as serve, on the fused stream.
            with websockets.sync.client.connect(f"{fuse.ws_base}/ws/hand", open_timeout=5) as ws:
                msg = json.loads(ws.recv(timeout=5))
            assert msg["topic"] == "/hand_followed" and msg["frame_id"] == "base_link" and "cameras" in msg
            # ... and the same rosbridge: a real ROS client library gets PointStamped in base_link.
            assert rosbridge_points(fuse.port)[-1]["header"]["frame_id"] == "base_link"
            time.sleep(2.0)
            t_kill = time.monotonic()
            cams["cam0"].kill()
            time.sleep(3.0)
            t_restart = time.monotonic()
            cams["cam0"].start()
            h = fuse.wait_health(lambda h: h["cameras"]["cam0"]["state"] == "contributing"
                                 and h["cameras"]["cam0"]["age_s"] < 0.2, 60)
            time.sleep(1.5)
            t_end = time.monotonic()
            sub.undeclare()
        finally:
            session.close()
    finally:
        for c in cams.values():
            c.stop()
        fuse.stop()
    before = window(t_kill - 2.0, t_kill)
    during = window(t_kill, t_restart)
    after = window(t_end - 1.0, t_end)
    assert before and during and after, (len(before), len(during), len(after), fuse.log())
    # Both cameras fused before; only cam1 once cam0 is dead (after its last reports go stale).
    assert sum(m["cameras"] == ["cam0", "cam1"] for _, m in before) > len(before) / 2
    late = [m for t, m in during if t > t_kill + 0.5]
    assert late and all(m["cameras"] == ["cam1"] for m in late), late[:3]
    # No gap in the fused stream around the failure, and positions all along.
    stamps = [t for t, _ in window(t_kill - 2.0, t_restart)]
    gaps = np.diff(stamps)
    assert gaps.max() < GAP_LIMIT_S, f"fused stream stopped for {gaps.max() * 1000:.0f} ms"
    assert np.mean(gaps > SLOW_GAP_S) <= SLOW_SHARE, np.sort(gaps)[-10:]
    assert all(m["position"] is not None for _, m in during)
    # Rejoined: both cameras again.
    assert sum(m["cameras"] == ["cam0", "cam1"] for _, m in after) > len(after) / 2
    assert h["cameras"]["cam0"]["reports"] > 0


def test_fuse_reports_dead_cameras_and_waits(tmp_path: Path) -> None:
    """No camera at all: the fusion waits, says which cameras are missing, and publishes waiting
    messages so a subscriber knows why nothing comes."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    fuse = ServerProcess(tmp_path, {"fuse": {"cameras": ["cam7", "cam8"]}, "zenoh": {"listen": [ep]}},
                         command="fuse", name="fuse")
    fuse.start()
    try:
        h = fuse.wait_health(lambda h: h["state"] == "waiting", 20)
        assert "cam7: waiting" in h["reason"] and h["cameras"]["cam8"]["reason"] == "no report yet"
        with websockets.sync.client.connect(f"{fuse.ws_base}/ws/hand", open_timeout=5) as ws:
            msg = json.loads(ws.recv(timeout=5))
        assert msg["state"] == "waiting" and msg["position"] is None and "no camera reports" in msg["reason"]
        from prometheus_client.parser import text_string_to_metric_families

        fams = {f.name: f for f in text_string_to_metric_families(fuse.get("/metrics").text)}
        waiting = [smp for smp in fams["handtrack_fuse_camera_state"].samples
                   if smp.labels["state"] == "waiting" and smp.value == 1.0]
        assert {smp.labels["camera"] for smp in waiting} == {"cam7", "cam8"}
        # A rejected config change leaves the running one: a camera named like the output.
        r = fuse.patch("/api/config", {"fuse": {"cameras": ["fused"]}})
        assert r.status_code == 422
        assert [c["name"] for c in fuse.get("/api/config").json()["fuse"]["cameras"]] == ["cam7", "cam8"]
    finally:
        fuse.stop()


def test_fuse_refuses_a_config_without_cameras(tmp_path: Path) -> None:
    import subprocess
    import sys

    cfg = tmp_path / "c.yaml"
    cfg.write_text("fuse: {cameras: []}\n")
    r = subprocess.run([sys.executable, "-m", "server.cli", "fuse", "--config", str(cfg)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "fuse.cameras" in r.stderr

"""Real inputs through the real server and the command line: errors name what is wrong, the
server stays up, and REST switches the source without restarting the process."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from pipeline.config import Config
from pipeline.recording import load_recording, save_recording
from pipeline.sources.rosbag import write_bag
from pipeline.sources.synthetic import synth_recording
from tests.conftest import ROOT, ServerProcess


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "server.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_missing_bag_and_absent_camera_keep_the_server_up(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, {"source": {"kind": "rosbag", "path": str(tmp_path / "nope.bag")}})
    srv.start()
    try:
        h = srv.wait_health(lambda h: h["state"] == "error", 10)
        assert "nope.bag: no such bag" in h["reason"]
        assert srv.get("/api/config").status_code == 200  # REST answers
        assert srv.patch("/api/config", {"source": {"kind": "camera"}}).status_code == 200
        h = srv.wait_health(lambda h: "camera" in (h["reason"] or "").lower(), 10)
        assert h["state"] == "error" and "no OpenNI2 camera found" in h["reason"]
        # Back to a working source, from REST, without restarting the process.
        good = tmp_path / "good.bag"
        write_bag(synth_recording("handover", 30, 0, "qvga"), good, Config(), ros=1)
        assert srv.patch("/api/config", {"source": {"kind": "rosbag", "path": str(good)}}).status_code == 200
        srv.wait_health(lambda h: h["state"] == "tracking", 15)
    finally:
        srv.stop()


def test_convert_and_track_a_bag(tmp_path: Path) -> None:
    rec = synth_recording("handover", 8, 1, "qvga")
    bag = tmp_path / "ros2bag"
    write_bag(rec, bag, Config(), ros=2, storage="mcap")
    out = tmp_path / "converted.npz"
    r = run("convert", str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "8 frames 320x240 with skeleton" in r.stderr
    back = load_recording(out)
    assert np.array_equal(back.rgb, rec.rgb) and back.skeleton is not None
    r = run("convert", str(tmp_path / "missing.bag"), "--out", str(out))
    assert r.returncode == 2 and "no such bag" in r.stderr and "Traceback" not in r.stderr


def test_record_what_the_source_delivers(tmp_path: Path) -> None:
    src = tmp_path / "src.npz"
    save_recording(synth_recording("handover", 6, 0, "qvga"), src)
    cfg = tmp_path / "c.yaml"
    cfg.write_text(json.dumps({"source": {"kind": "replay", "path": str(src), "loop": False, "realtime": False}}))
    out = tmp_path / "rec.npz"
    r = run("record", "--out", str(out), "--seconds", "5", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    assert len(load_recording(out)) == 6
    cam = tmp_path / "cam.yaml"
    cam.write_text(json.dumps({"source": {"kind": "camera"}}))
    r = run("record", "--out", str(out), "--seconds", "1", "--config", str(cam))
    assert r.returncode == 2 and "no OpenNI2 camera" in r.stderr

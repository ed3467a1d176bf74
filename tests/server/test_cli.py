"""The command line, run as a user runs it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "server.cli", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)


def test_synth_then_track_gives_one_line_per_frame(tmp_path: Path) -> None:
    rec = tmp_path / "scene.npz"
    r = run("synth", "--scenario", "handover", "--frames", "12", "--seed", "3", "--out", str(rec))
    assert r.returncode == 0, r.stderr
    data = np.load(rec)
    assert data["rgb"].shape == (12, 480, 640, 3) and data["hand_gt"].shape == (12, 3)
    out = tmp_path / "poses.jsonl"
    r = run("track", str(rec), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "12 frames" in r.stderr
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert [m["seq"] for m in lines] == list(range(12))
    for m in lines:
        err = np.linalg.norm([m["position"][k] for k in "xyz"] - data["hand_gt"][m["seq"]])
        assert err < 0.03


def test_track_names_the_missing_key(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, rgb=np.zeros((2, 4, 4, 3), np.uint8), stamp=np.zeros(2), K=np.eye(3))
    r = run("track", str(bad), "--out", str(tmp_path / "o.jsonl"))
    assert r.returncode == 2 and "'depth'" in r.stderr and "Traceback" not in r.stderr


def test_serve_refuses_a_bad_config_naming_the_field(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("skin:\n  depth:\n    near_m: 2\n    far_m: 1\n")
    r = run("serve", "--config", str(cfg), "--port", "0")
    assert r.returncode == 2 and "skin.depth" in r.stderr and "near_m" in r.stderr


def test_help_lists_the_commands() -> None:
    r = run("--help")
    assert r.returncode == 0 and all(c in r.stdout for c in ("serve", "track", "synth"))


def test_convert_lists_a_bags_topics_and_converts_with_a_substitute(tmp_path: Path) -> None:
    from pipeline.config import Config, apply_patch
    from pipeline.sources.rosbag import write_bag
    from pipeline.sources.synthetic import synth_recording

    bag = tmp_path / "openni.bag"
    rect = apply_patch(Config(), {"source": {"topics": {"color": "/camera/rgb/image_rect_color"}}})
    write_bag(synth_recording("handover", 3, 0), bag, rect, ros=1)
    r = run("convert", str(bag), "--list")
    assert r.returncode == 0, r.stderr
    assert "| /camera/rgb/image_rect_color | sensor_msgs/msg/Image | 3 | rgb8 | color |" in r.stdout
    out = tmp_path / "openni.npz"
    r = run("convert", str(bag), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "using /camera/rgb/image_rect_color" in r.stderr and np.load(out)["rgb"].shape[0] == 3
    r = run("convert", str(bag))
    assert r.returncode == 2 and "--out" in r.stderr


def test_track_and_record_write_foxglove_mcap(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    rec = tmp_path / "scene.npz"
    assert run("synth", "--frames", "6", "--out", str(rec)).returncode == 0
    mcap = tmp_path / "track.mcap"
    r = run("track", str(rec), "--out", str(tmp_path / "p.jsonl"), "--mcap", str(mcap))
    assert r.returncode == 0, r.stderr
    with open(mcap, "rb") as f:
        topics = [c.topic for _, c, _ in make_reader(f).iter_messages()]
    assert topics.count("/scene") == 6 and topics.count("/camera/image") == 6
    cfg = tmp_path / "replay.yaml"
    cfg.write_text(f"source:\n  kind: replay\n  path: {rec}\n  realtime: false\n  loop: false\n")
    out = tmp_path / "rec.mcap"
    r = run("record", "--mcap", str(out), "--seconds", "5", "--config", str(cfg))
    assert r.returncode == 0, r.stderr
    with open(out, "rb") as f:
        topics = [c.topic for _, c, _ in make_reader(f).iter_messages()]
    assert topics.count("/cloud") == 6 and topics.count("/tf") == 6
    r = run("record", "--seconds", "1", "--config", str(cfg))
    assert r.returncode == 2 and "--out" in r.stderr

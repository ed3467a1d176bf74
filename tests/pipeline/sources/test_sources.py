"""Replay pacing and end, the camera source without a camera, and switching sources at run time."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import pytest

from pipeline.config import Config, apply_patch
from pipeline.graph import build_graph
from pipeline.recording import save_recording
from pipeline.sources.camera import CameraSource, CameraUnavailable
from pipeline.sources.replay import ReplaySource
from pipeline.sources.synthetic import synth_recording


def test_replay_speed_scales_the_pace() -> None:
    rec = synth_recording("handover", 3, 0, "qvga")
    assert ReplaySource(rec, realtime=True).period_s() == pytest.approx(1 / 30)
    assert ReplaySource(rec, realtime=True, speed=4).period_s() == pytest.approx(1 / 120)
    assert ReplaySource(rec, realtime=False).period_s() is None


async def test_end_of_recording_is_waiting_with_the_reason(tmp_path: Path) -> None:
    path = tmp_path / "r.npz"
    save_recording(synth_recording("handover", 10, 0, "qvga"), path)
    cfg = apply_patch(Config(), {"source": {"kind": "replay", "path": str(path), "loop": False, "speed": 3}})
    g = build_graph(cfg)
    async with g:
        await asyncio.wait_for(g.end_of_stream.wait(), 10)
        await asyncio.sleep(0.3)
        h = g.health()
    assert h["state"] == "waiting" and h["reason"] == "end of recording"


def test_camera_without_a_device_is_a_clear_error() -> None:
    with pytest.raises(CameraUnavailable, match="no OpenNI2 camera"):
        CameraSource("openni2").open()
    with pytest.raises(CameraUnavailable, match=r"pip install 'handtrack-rgbd\[realsense\]'|no RealSense camera"):
        CameraSource("realsense").open()


async def test_absent_camera_puts_the_graph_in_error_and_keeps_retrying() -> None:
    g = build_graph(apply_patch(Config(), {"source": {"kind": "camera"}}))
    async with g:
        deadline = time.monotonic() + 5
        while g.health()["state"] != "error" and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        h = g.health()
        assert h["state"] == "error" and "no OpenNI2 camera" in h["reason"]
        await asyncio.sleep(1.0)
        assert g.health()["nodes"]["capture"]["restarts"] >= 2  # retried, with back-off
        # Switching the source at run time (as PATCH /api/config does) recovers.
        g.set_config(apply_patch(Config(), {"source": {"resolution": "qvga"}}))
        deadline = time.monotonic() + 15
        while g.health()["state"] != "tracking" and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        assert g.health()["state"] == "tracking"

"""Replay pacing and end, the camera source without a camera, and switching sources at run time."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.graph import build_graph
from pipeline.recording import save_recording
from pipeline.sources.camera import CameraSource, CameraUnavailable
from pipeline.sources.replay import ReplaySource
from pipeline.sources.synthetic import SyntheticScene, SyntheticSource, synth_recording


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


def test_a_read_in_flight_ends_when_the_synthetic_worker_closes() -> None:
    # The server stopping closes the source while a thread still waits for the next frame; that
    # wait must end with the source, or the executor's shutdown holds the exit for its whole timeout.
    import threading

    from pipeline.sources.synthetic import SyntheticSource

    src = SyntheticSource("handover", "qvga", fps=0.2, process=True, wall_clock=True)  # next frame up to 5 s away
    src.open()
    errors: list[BaseException] = []

    def read() -> None:
        try:
            src.read()
        except RuntimeError as e:
            errors.append(e)

    t = threading.Thread(target=read, daemon=True)
    t.start()
    time.sleep(0.3)
    src.close()
    t.join(timeout=3.0)
    assert not t.is_alive(), "the read outlived the source by seconds"
    if errors:  # a frame may have come just in time; otherwise the wait ends with a clear error
        assert "closed" in str(errors[0])


def test_worker_frames_are_the_scenes_own_through_the_ring() -> None:
    """Frames rendered in the worker process come through the memory-mapped ring exactly as the
    scene renders them in-process (more frames than the ring has slots, so slots are reused), stay
    intact after the worker has written their slot again, and leave no file behind."""
    import glob
    import os
    import tempfile

    from pipeline.sources.worker import PREFETCH, SPARE_SLOTS

    where = "/dev/shm" if os.path.isdir("/dev/shm") else tempfile.gettempdir()
    before = set(glob.glob(os.path.join(where, "handtrack-render-*")))
    scene = SyntheticScene("handover", "qvga", 0)
    src = SyntheticSource("handover", "qvga", 0, process=True)
    src.open()
    try:
        got = [src.read() for _ in range(3 * (PREFETCH + SPARE_SLOTS))]
        time.sleep(0.5)  # the worker has rendered ahead into the slots of the first frames again
        for i, f in enumerate(got):
            want = scene.render(i)
            assert f.seq == i
            assert np.array_equal(f.rgb, want.rgb) and np.array_equal(f.depth_mm, want.depth_mm)
            assert np.array_equal(f.skeleton_m, want.skeleton_m, equal_nan=True)
            assert np.array_equal(f.hand_gt_m, want.hand_gt_m, equal_nan=True)
    finally:
        src.close()
    assert set(glob.glob(os.path.join(where, "handtrack-render-*"))) <= before


def test_ring_file_falls_back_when_shared_memory_is_full(monkeypatch: pytest.MonkeyPatch) -> None:
    """No room in /dev/shm (a container's is often 64 MB): the ring goes to the temporary directory,
    its space reserved; no room anywhere is a clear OSError, nothing left behind."""
    import errno
    import os
    import tempfile

    from pipeline.sources import worker

    real = os.posix_fallocate
    seen: list[str] = []

    def full_shm(fd: int, offset: int, size: int) -> None:
        path = os.readlink(f"/proc/self/fd/{fd}")
        seen.append(path)
        if path.startswith("/dev/shm/"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(fd, offset, size)

    monkeypatch.setattr(os, "posix_fallocate", full_shm)
    path = worker._ring_file(1 << 20)
    try:
        assert path.startswith(tempfile.gettempdir()) and os.path.getsize(path) == 1 << 20
    finally:
        os.unlink(path)

    def full(fd: int, offset: int, size: int) -> None:
        seen.append(os.readlink(f"/proc/self/fd/{fd}"))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "posix_fallocate", full)
    with pytest.raises(OSError, match="No space"):
        worker._ring_file(1 << 20)
    assert not any(os.path.exists(p) for p in seen)

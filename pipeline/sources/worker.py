"""Render synthetic frames in a separate process, a frame or two ahead.

A camera driver hands over frames from C code without holding Python's GIL; a synthetic scene
rendered in the server's own process would compete for it with the pipeline (and add up to a
switch interval of latency to every frame). So the live synthetic source renders in a worker
process and only receives the finished arrays.

The images travel through a ring of slots in one memory-mapped file (in /dev/shm where there is
one), not through the queue's pipe: pickling 1.5 MB a frame into a pipe and out again cost both
processes about 2-3 ms of CPU a frame; the queue carries the slot number and the small arrays.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import queue
import tempfile
import time
from typing import Any

import numpy as np

from pipeline.messages import Frame

PREFETCH = 2
# Slots: the queued frames, the one the server is copying out and the one being written.
SPARE_SLOTS = 2


def _ring_bytes(slots: int, h: int, w: int) -> int:
    """The ring file's size: per slot, the colour (3 bytes a pixel), then the depth (2 bytes)."""
    return slots * h * w * (3 + 2)


def _ring(path: str, slots: int, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """The ring's (slots, h, w, 3) uint8 colour and (slots, h, w) uint16 depth views of the file."""
    rgb_bytes = slots * h * w * 3
    mm = np.memmap(path, dtype=np.uint8, mode="r+", shape=(_ring_bytes(slots, h, w),))
    return mm[:rgb_bytes].reshape(slots, h, w, 3), mm[rgb_bytes:].view(np.uint16).reshape(slots, h, w)


def _ring_file(size: int) -> str:
    """A file of ``size`` bytes for the ring, its space reserved up front (a full tmpfs would
    otherwise show as a SIGBUS on the first write to the mapping): in /dev/shm, else (no such
    directory, or no room in it: a container's is often 64 MB) in the temporary directory."""
    dirs = [d for d in ("/dev/shm",) if os.path.isdir(d) and os.access(d, os.W_OK)] + [tempfile.gettempdir()]
    for i, d in enumerate(dirs):
        fd, path = tempfile.mkstemp(prefix="handtrack-render-", suffix=".ring", dir=d)
        try:
            if hasattr(os, "posix_fallocate"):
                os.posix_fallocate(fd, 0, size)
            else:
                os.ftruncate(fd, size)
            return path
        except OSError:
            os.unlink(path)
            if i == len(dirs) - 1:
                raise
        finally:
            os.close(fd)
    raise AssertionError("unreachable")


def _serve(args: tuple[Any, ...], out: Any, stop: Any, wall_clock: bool, ring: tuple[str, int, int, int]) -> None:
    from pipeline.sources.scenes import SyntheticScene

    scene = SyntheticScene(*args)
    path, slots, h, w = ring
    ring_rgb, ring_depth = _ring(path, slots, h, w)
    # Both processes have it mapped now: its name can go (nothing is left behind in /dev/shm if
    # either is killed; the mappings stay valid until both are gone).
    with contextlib.suppress(FileNotFoundError):
        os.unlink(path)
    fps = scene.fps
    parent = mp.parent_process()
    written = 0
    # Wall clock (a world shared by several servers): frame i is the moment i / fps of Unix time,
    # rendered once that moment has come (a camera cannot deliver a frame before it is taken).
    i = math.floor(time.time() * fps) + 1 if wall_clock else 0
    while not stop.is_set():
        if wall_clock:
            wait = i / fps - time.time()
            if wait > 0:
                time.sleep(wait)
        f = scene.render(i)
        # Slots in the order written (frame numbers skip on the wall clock): the oldest one a frame
        # can still be in (queued or being copied out) is ``slots - 1`` writes back.
        slot = written % slots
        written += 1
        ring_rgb[slot] = f.rgb
        ring_depth[slot] = f.depth_mm
        while not stop.is_set():
            if parent is not None and not parent.is_alive():
                return  # the server died without stopping us: do not render for nobody
            try:
                out.put((i, f.stamp_s, slot, f.K, f.skeleton_m, f.hand_gt_m, f.face_gt_m, f.faces_gt_m),
                        timeout=0.2)
                break
            except queue.Full:
                continue
        i = max(i + 1, math.floor(time.time() * fps)) if wall_clock else i + 1


class RenderWorker:
    """A process rendering frames 0, 1, 2, ... of a scene; ``next()`` returns them in order."""

    def __init__(self, args: tuple[Any, ...], wall_clock: bool = False):
        from pipeline.sources.render import intrinsics

        ctx = mp.get_context("spawn")  # no fork: the server has threads
        depth = 1 if wall_clock else PREFETCH
        self._queue = ctx.Queue(maxsize=depth)
        self._stop = ctx.Event()
        # Every slot a frame can be in at once: queued (``depth``), being copied out, being written.
        _, w, h = intrinsics(args[1])
        slots = depth + SPARE_SLOTS
        self._path = _ring_file(_ring_bytes(slots, h, w))
        self._ring = _ring(self._path, slots, h, w)
        self._proc = ctx.Process(target=_serve, args=(args, self._queue, self._stop, wall_clock,
                                                      (self._path, slots, h, w)), daemon=True, name="handtrack-render")
        self._proc.start()

    def next(self, timeout_s: float = 30.0) -> Frame:
        # Waited for in short slices: a read in flight when the source is closed (the server
        # stopping) must end at once, not hold the executor's shutdown for the whole timeout.
        deadline = time.monotonic() + timeout_s
        while True:
            if self._stop.is_set():
                raise RuntimeError("synthetic render worker closed")
            try:
                i, stamp, slot, K, skel, hand, face, faces = self._queue.get(
                    timeout=max(0.0, min(0.2, deadline - time.monotonic())))
                break
            except queue.Empty:
                if time.monotonic() >= deadline:
                    alive = self._proc.is_alive()
                    raise RuntimeError(f"synthetic render worker {'stalled' if alive else 'died'}") from None
        # Copied out of the ring: the worker writes this slot again a few frames on, and the graph
        # may hold a frame longer than that (the latest value of a channel).
        rgb, depth = np.array(self._ring[0][slot]), np.array(self._ring[1][slot])
        return Frame(i, stamp, rgb, depth, K, skel, hand, face, faces)

    def close(self) -> None:
        self._stop.set()
        self._proc.join(timeout=2)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2)
        self._queue.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self._path)  # the worker had not got as far as opening it

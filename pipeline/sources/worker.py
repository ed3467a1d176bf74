"""Render synthetic frames in a separate process, a frame or two ahead.

A camera driver hands over frames from C code without holding Python's GIL; a synthetic scene
rendered in the server's own process would compete for it with the pipeline (and add up to a
switch interval of latency to every frame). So the live synthetic source renders in a worker
process and only receives the finished arrays.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import queue
import time
from typing import Any

from pipeline.messages import Frame

PREFETCH = 2


def _serve(args: tuple[Any, ...], out: Any, stop: Any, wall_clock: bool) -> None:
    from pipeline.sources.scenes import SyntheticScene

    scene = SyntheticScene(*args)
    fps = scene.fps
    parent = mp.parent_process()
    # Wall clock (a world shared by several servers): frame i is the moment i / fps of Unix time,
    # rendered once that moment has come (a camera cannot deliver a frame before it is taken).
    i = math.floor(time.time() * fps) + 1 if wall_clock else 0
    while not stop.is_set():
        if wall_clock:
            wait = i / fps - time.time()
            if wait > 0:
                time.sleep(wait)
        f = scene.render(i)
        while not stop.is_set():
            if parent is not None and not parent.is_alive():
                return  # the server died without stopping us: do not render for nobody
            try:
                out.put((i, f.stamp_s, f.rgb, f.depth_mm, f.K, f.skeleton_m, f.hand_gt_m, f.face_gt_m, f.faces_gt_m),
                        timeout=0.2)
                break
            except queue.Full:
                continue
        i = max(i + 1, math.floor(time.time() * fps)) if wall_clock else i + 1


class RenderWorker:
    """A process rendering frames 0, 1, 2, ... of a scene; ``next()`` returns them in order."""

    def __init__(self, args: tuple[Any, ...], wall_clock: bool = False):
        ctx = mp.get_context("spawn")  # no fork: the server has threads
        self._queue = ctx.Queue(maxsize=1 if wall_clock else PREFETCH)
        self._stop = ctx.Event()
        self._proc = ctx.Process(target=_serve, args=(args, self._queue, self._stop, wall_clock), daemon=True,
                                 name="handtrack-render")
        self._proc.start()

    def next(self, timeout_s: float = 30.0) -> Frame:
        # Waited for in short slices: a read in flight when the source is closed (the server
        # stopping) must end at once, not hold the executor's shutdown for the whole timeout.
        deadline = time.monotonic() + timeout_s
        while True:
            if self._stop.is_set():
                raise RuntimeError("synthetic render worker closed")
            try:
                i, stamp, rgb, depth, K, skel, hand, face, faces = self._queue.get(
                    timeout=max(0.0, min(0.2, deadline - time.monotonic())))
                break
            except queue.Empty:
                if time.monotonic() >= deadline:
                    alive = self._proc.is_alive()
                    raise RuntimeError(f"synthetic render worker {'stalled' if alive else 'died'}") from None
        return Frame(i, stamp, rgb, depth, K, skel, hand, face, faces)

    def close(self) -> None:
        self._stop.set()
        self._proc.join(timeout=2)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2)
        self._queue.close()

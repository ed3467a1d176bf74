"""The skeleton branch: the body tracker's 15 joints, as openni_tracker would publish them.

Joints come from the frame (the synthetic scene, a recording or a bag carry them), or from the
``/tf`` of a body tracker running elsewhere, subscribed over rosbridge with roslibpy: its frames
(``head_1``, ``left_hand_1``, ...) are composed to the colour camera's optical frame at the
frame's stamp, and the user nearest the robot is taken.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np

from pipeline.config import Config
from pipeline.messages import Frame, Joints
from pipeline.sources.tf import TfBuffer, skeleton_at

log = logging.getLogger("handtrack.skeleton")


class RosbridgeTf:
    """A /tf subscription over rosbridge (roslibpy, which reconnects by itself) into a TfBuffer."""

    def __init__(self, url: str, topic: str):
        try:
            import roslibpy
        except ImportError:
            raise RuntimeError("an external skeleton over rosbridge needs roslibpy: pip install 'handtrack-rgbd[ros]'"
                               ) from None
        self.url, self.topic = url, topic
        self.buffer = TfBuffer(tolerance_s=0.25)
        self.lock = threading.Lock()
        self.received = 0
        self._ros = roslibpy.Ros(host=url, port=None)
        self._topic = roslibpy.Topic(self._ros, topic, "tf2_msgs/TFMessage")
        self._topic.subscribe(self._on_tf)  # sent once connected, and again after every reconnection
        # Connect in the background: the skeleton node runs on the event loop and must not wait.
        threading.Thread(target=self._start, name="rosbridge-tf", daemon=True).start()

    def _start(self) -> None:
        try:
            self._ros.run(timeout=2)
        except Exception as exc:
            log.warning("rosbridge %s not reachable yet (%s); retrying in the background", self.url, exc)

    @property
    def connected(self) -> bool:
        return bool(self._ros.is_connected)

    def _on_tf(self, msg: dict[str, Any]) -> None:
        with self.lock:
            for tr in msg.get("transforms", []):
                h, t, q = tr["header"], tr["transform"]["translation"], tr["transform"]["rotation"]
                st = h["stamp"]
                stamp = st.get("secs", st.get("sec", 0)) + st.get("nsecs", st.get("nanosec", 0)) * 1e-9
                self.buffer.add(h["frame_id"], tr["child_frame_id"], stamp, (t["x"], t["y"], t["z"]),
                                (q["x"], q["y"], q["z"], q["w"]))
                self.received += 1

    def close(self) -> None:
        try:
            self._topic.unsubscribe()
            self._ros.close()
        except Exception:
            log.exception("closing the rosbridge connection")


class SkeletonNode:
    """Consumes a ``Frame``; produces ``Joints`` (15,3) metres in the camera frame, NaN where the
    tracker has no joint. A frame without any body tracker data gives all-NaN joints, so the
    selector still sees one skeleton message per frame. Cheap: runs on the event loop."""

    name = "skeleton"

    def __init__(self) -> None:
        self.waiting_reason: str | None = None
        self._ext: RosbridgeTf | None = None

    def open(self) -> None:
        pass

    def close(self) -> None:
        if self._ext is not None:
            self._ext.close()
            self._ext = None

    def _external(self, cfg: Config, frame: Frame) -> np.ndarray:
        sc = cfg.skeleton
        if self._ext is None or (self._ext.url, self._ext.topic) != (sc.rosbridge_url, sc.tf_topic):
            self.close()
            self._ext = RosbridgeTf(sc.rosbridge_url, sc.tf_topic)
        with self._ext.lock:
            pos = skeleton_at(self._ext.buffer, frame.stamp_s, cfg.source.frames.camera, cfg.source.frames.joint,
                              np.asarray(cfg.robot.camera_position_m))
        if not self._ext.connected:
            self.waiting_reason = f"no connection to the body tracker's rosbridge at {sc.rosbridge_url}"
        return pos

    def process(self, cfg: Config, frame: Frame) -> Joints:
        self.waiting_reason = None
        if cfg.skeleton.source == "rosbridge":
            pos = self._external(cfg, frame)
        elif frame.skeleton_m is None:
            pos = np.full((15, 3), np.nan)
        else:
            pos = np.asarray(frame.skeleton_m, dtype=np.float64)
            if pos.shape != (15, 3):
                raise ValueError(f"skeleton must be (15,3), got {pos.shape}")
        if self.waiting_reason is None and not np.isfinite(pos).all(axis=1).any():
            self.waiting_reason = "no person tracked"
        return Joints(frame.seq, frame.stamp_s, pos)

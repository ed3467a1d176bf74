"""Live RGB-D cameras: OpenCV's OpenNI2 backend (Kinect, Xtion) or Intel RealSense (pyrealsense2,
an optional extra: ``pip install handtrack-rgbd[realsense]``).

When the device or the library is absent, ``open`` raises ``CameraUnavailable`` with a reason: the
engine reports the node (and the graph) in state ``error`` with it and retries with back-off, so
plugging the camera in later, or back in after it was pulled out, recovers by itself.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from pipeline.messages import Frame

# Kinect-class defaults when the driver does not report intrinsics.
DEFAULT_K = np.array([[525.0, 0.0, 319.5], [0.0, 525.0, 239.5], [0.0, 0.0, 1.0]])


class CameraUnavailable(RuntimeError):
    pass


class CameraSource:
    name = "capture"

    def __init__(self, device: str = "openni2", fps: float = 30.0):
        if device not in ("openni2", "realsense"):
            raise ValueError(f"unknown camera device {device!r} (openni2 or realsense)")
        self.device = device
        self.fps = fps
        self._cap: Any = None
        self._pipe: Any = None
        self._align: Any = None
        self._K = DEFAULT_K
        self._seq = 0

    def period_s(self) -> float | None:
        return None  # the device paces itself: read() blocks until the next frame

    def open(self) -> None:
        if self.device == "realsense":
            self._open_realsense()
        else:
            self._open_openni2()

    def _open_openni2(self) -> None:
        import cv2

        cap = cv2.VideoCapture(cv2.CAP_OPENNI2)
        if not cap.isOpened():
            cap.release()
            raise CameraUnavailable("no OpenNI2 camera found (is it plugged in? does this OpenCV build have the "
                                    "OpenNI2 backend? pip's opencv-python-headless does not)")
        cap.set(cv2.CAP_OPENNI_REGISTRATION, 1)  # type: ignore[attr-defined]
        self._cap = cap

    def _open_realsense(self) -> None:
        try:
            import pyrealsense2 as rs
        except ImportError:
            raise CameraUnavailable("pyrealsense2 is not installed: pip install 'handtrack-rgbd[realsense]'") from None
        ctx = rs.context()
        if len(ctx.query_devices()) == 0:
            raise CameraUnavailable("no RealSense camera found (is it plugged in?)")
        pipe, conf = rs.pipeline(), rs.config()
        conf.enable_stream(rs.stream.color, 640, 480, rs.format.rgb8, 30)
        conf.enable_stream(rs.stream.depth, 640, 480, rs.format.z16, 30)
        profile = pipe.start(conf)
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self._K = np.array([[intr.fx, 0, intr.ppx], [0, intr.fy, intr.ppy], [0, 0, 1.0]])
        self._pipe, self._align = pipe, rs.align(rs.stream.color)
        scale = profile.get_device().first_depth_sensor().get_depth_scale()
        self._depth_to_mm = scale * 1000.0

    def read(self) -> Frame:
        if self.device == "realsense":
            return self._read_realsense()
        import cv2

        if self._cap is None:
            raise CameraUnavailable("camera not open")
        if not self._cap.grab():
            raise CameraUnavailable("the OpenNI2 camera stopped delivering frames (unplugged?)")
        ok_d, depth = self._cap.retrieve(None, cv2.CAP_OPENNI_DEPTH_MAP)
        ok_c, bgr = self._cap.retrieve(None, cv2.CAP_OPENNI_BGR_IMAGE)
        if not (ok_d and ok_c):
            raise CameraUnavailable("the OpenNI2 camera returned an incomplete frame")
        return self._frame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), depth.astype(np.uint16))

    def _read_realsense(self) -> Frame:
        if self._pipe is None:
            raise CameraUnavailable("camera not open")
        try:
            frames = self._align.process(self._pipe.wait_for_frames(2000))
        except RuntimeError as exc:
            raise CameraUnavailable(f"the RealSense camera stopped delivering frames: {exc}") from None
        color, depth = frames.get_color_frame(), frames.get_depth_frame()
        rgb = np.asanyarray(color.get_data()).copy()
        d = np.asanyarray(depth.get_data()).astype(np.float32) * self._depth_to_mm
        return self._frame(rgb, np.clip(d, 0, 65535).astype(np.uint16))

    def _frame(self, rgb: np.ndarray, depth: np.ndarray) -> Frame:
        self._seq += 1
        return Frame(self._seq, time.time(), rgb, depth, self._K.copy())

    def close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        if self._pipe is not None:
            try:
                self._pipe.stop()
            finally:
                self._pipe = None

"""Sensor variants for the random suite (``handtrack eval --random N --sensor S``): each rendered frame
degraded before tracking, the truth unchanged. The rules' constants were set for a Kinect-class
sensor (its depth noise model, its resolution) and for this renderer's bodies; these variants show
how they hold on a worse or different one (``joined``: another body model, not a sensor)."""

from __future__ import annotations

from typing import Any

import numpy as np

# What ``sensor`` does to each frame (the episode's own sensor model is applied first):
SENSORS = {
    "as_rendered": "the episode's own sensor (depth noise 0.7-1.6 x Kinect-class, colour noise 2-5)",
    "upscaled": "twice the resolution (1280 x 960: colour bilinear, depth nearest, intrinsics scaled)",
    "depth_noise": "more depth noise: a further 1.5 mm + 3 mm x (z - 0.4 m)^2 standard deviation",
    "depth_holes": "one depth pixel in 20 without a reading, at random",
    "colour_noise": "a further colour noise of standard deviation 6 per channel",
    "wide": "a wide-angle lens: the same 640 x 480 with 0.75 x the focal length (394 px, 78 degrees across, "
            "a RealSense-class camera's), rendered so",
    "clean": "a noise-free sensor, as another renderer would give: no depth or colour noise (depth in whole "
             "millimetres, colour in 8 bits as before), the scene the same",
    "joined": "another body model, as a mesh renderer would give: the arms' parts joined, the forearm running "
              "on into the hand (a wrist about 3 cm thick) and each segment into the next at the elbow (about "
              "7 cm thick), where the suite's ellipsoids taper to waists with background between; the scene "
              "otherwise the same",
    "shadows": "structured-light shadows: no depth where the projector, 7.5 cm to the camera's right, is "
               "hidden by a nearer surface (a band left of every nearer edge, as wide as the disparity step)",
}
# Variants that are another camera, not a degraded frame: rendered with this focal length scale.
FOCAL_SCALE = {"wide": 0.75}
# ... and with the sensor's noise times this.
NOISE_SCALE = {"clean": 0.0}
# ... and with this body model (``Episode(joined_limbs=True)``).
JOINED = frozenset({"joined"})
PROJECTOR_BASELINE_M = 0.075  # a Kinect-class projector-to-camera baseline
MAX_SHADOW_PX = 96  # wider than any step of disparity between 0.4 m and infinity at VGA


def check(sensor: str) -> None:
    """ValueError naming the variants when ``sensor`` is not one of ``SENSORS``."""
    if sensor not in SENSORS:
        raise ValueError(f"unknown sensor {sensor!r} (one of {', '.join(SENSORS)})")


def degrade(frame: Any, sensor: str, rng: np.random.Generator) -> Any:
    """``frame`` as the ``sensor`` variant would deliver it (``SENSORS``)."""
    import dataclasses

    import cv2

    check(sensor)
    if sensor == "as_rendered" or sensor in FOCAL_SCALE or sensor in NOISE_SCALE or sensor in JOINED:
        return frame  # rendered so, not applied after
    if sensor == "upscaled":
        K = frame.K.copy()
        K[:2] *= 2.0
        K[:2, 2] += 0.5  # pixel centres: (u + 0.5) * 2 - 0.5
        return dataclasses.replace(
            frame, K=K, rgb=cv2.resize(frame.rgb, None, fx=2, fy=2, interpolation=cv2.INTER_LINEAR),
            depth_mm=cv2.resize(frame.depth_mm, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST))
    if sensor == "depth_noise":
        d = frame.depth_mm.astype(np.float32)
        sd = 1.5 + 3.0 * np.maximum(d / 1000.0 - 0.4, 0.0) ** 2
        noisy = np.where(d > 0, np.clip(d + rng.normal(0.0, 1.0, d.shape) * sd, 1, 65535), 0)
        return dataclasses.replace(frame, depth_mm=noisy.astype(np.uint16))
    if sensor == "depth_holes":
        return dataclasses.replace(frame, depth_mm=np.where(rng.random(frame.depth_mm.shape) < 0.05, 0,
                                                            frame.depth_mm).astype(np.uint16))
    if sensor == "shadows":
        return dataclasses.replace(frame, depth_mm=shadowed(frame.depth_mm, float(frame.K[0, 0])))
    assert sensor == "colour_noise"
    rgb = frame.rgb.astype(np.float32) + rng.normal(0.0, 6.0, frame.rgb.shape)
    return dataclasses.replace(frame, rgb=np.clip(rgb, 0, 255).astype(np.uint8))


def shadowed(depth_mm: np.ndarray, fx: float, baseline_m: float = PROJECTOR_BASELINE_M) -> np.ndarray:
    """``depth_mm`` with the readings a structured-light sensor cannot make removed: a point is lit
    by the projector (``baseline_m`` to the camera's right) unless a nearer surface ``k`` pixels to
    its right covers it in the projector's view, i.e. its disparity exceeds the point's by ``k`` or
    more (disparity ``fx * baseline / z``). One shifted comparison per pixel offset, not per pixel."""
    d = depth_mm.astype(np.float32)
    disp = np.where(d > 0, np.float32(fx * baseline_m * 1000.0) / np.maximum(d, 1.0), np.float32(0.0))
    w = d.shape[1]
    shadow = np.zeros(d.shape, dtype=bool)
    for k in range(1, min(MAX_SHADOW_PX, w - 1) + 1):
        shadow[:, : w - k] |= disp[:, k:] - disp[:, : w - k] >= k
    return np.where(shadow, 0, depth_mm).astype(depth_mm.dtype)

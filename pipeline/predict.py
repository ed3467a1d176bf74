"""Prediction between frames, at the controller's rate: the skin branch's constant-velocity model
extrapolated from the last real estimate to the publish time, with a growing covariance.

Pure functions over published messages, so the server can run one predictor per client rate.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np


def predictable(msg: dict[str, Any]) -> bool:
    """A real estimate that predictions may start from: tracking, with position and velocity."""
    return (msg.get("state") == "tracking" and msg.get("position") is not None and msg.get("velocity") is not None
            and msg.get("source") != "predicted")


def predict(anchor: dict[str, Any], t_s: float, accel_noise: float, max_horizon_s: float) -> dict[str, Any] | None:
    """The ``/hand_followed`` message predicted for time ``t_s`` from ``anchor`` (a real message),
    or None beyond ``max_horizon_s`` after the anchor's capture stamp (or before it)."""
    dt = t_s - float(anchor["stamp"])
    if dt < 0 or dt > max_horizon_s:
        return None
    p, v = anchor["position"], anchor["velocity"]
    pos = {k: p[k] + v[k] * dt for k in ("x", "y", "z")}
    cov0 = np.asarray(anchor["covariance"] if anchor.get("covariance") else np.zeros(9), dtype=np.float64)
    # Growth of a constant-velocity model under white acceleration noise: q^2 dt^4 / 4 per axis,
    # plus what the velocity's own uncertainty adds (taken as a tenth of a metre per second).
    grow = (accel_noise**2) * dt**4 / 4 + (0.1 * dt) ** 2
    cov = cov0 + (np.eye(3) * grow).ravel()
    return {"topic": "/hand_followed", "seq": anchor["seq"], "stamp": t_s, "published": time.time(),
            "frame_id": anchor["frame_id"], "position": pos, "source": "predicted", "state": "tracking",
            "reason": None, "covariance": [float(c) for c in cov], "velocity": v, "horizon_s": round(dt, 6),
            "skeleton": anchor.get("skeleton")}

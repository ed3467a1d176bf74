"""Predicted ``/hand_followed`` messages between frames (``/ws/hand?rate=HZ``)."""

from __future__ import annotations

import pytest

from pipeline.predict import predict, predictable

ANCHOR = {"topic": "/hand_followed", "seq": 7, "stamp": 10.0, "frame_id": "camera", "state": "tracking",
          "source": "skin", "position": {"x": 0.1, "y": 0.0, "z": 1.0}, "velocity": {"x": 1.0, "y": 0.0, "z": -0.5},
          "covariance": [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4], "skeleton": False}


def test_a_prediction_moves_along_the_velocity_and_keeps_what_the_estimate_rested_on() -> None:
    p = predict(ANCHOR, 10.05, 5.0, 0.1)
    assert p is not None and p["source"] == "predicted" and p["seq"] == 7 and p["horizon_s"] == pytest.approx(0.05)
    assert p["position"]["x"] == pytest.approx(0.15) and p["position"]["z"] == pytest.approx(0.975)
    assert p["covariance"][0] > ANCHOR["covariance"][0]  # less certain the farther ahead
    # A prediction from a skin-only estimate is a skin-only estimate too.
    assert p["skeleton"] is False and predict({**ANCHOR, "skeleton": True}, 10.05, 5.0, 0.1)["skeleton"] is True
    assert not predictable(p) and predictable(ANCHOR)


def test_no_prediction_beyond_the_horizon_or_before_the_frame() -> None:
    assert predict(ANCHOR, 10.2, 5.0, 0.1) is None and predict(ANCHOR, 9.9, 5.0, 0.1) is None

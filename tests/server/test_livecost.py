"""The benchmark's Zenoh latency measured for real: ``handtrack serve`` replaying a recording (a
camera's feed) and with the synthetic scene, a plain Zenoh subscriber on loopback."""

from __future__ import annotations

from server.livecost import zenoh_latencies


def test_zenoh_latency_from_a_replayed_camera_and_the_synthetic_scene() -> None:
    r = zenoh_latencies(frames=10, seconds=2.0)
    assert r["source"] == "replay" and r["synthetic"]["source"] == "synthetic"
    for z in (r, r["synthetic"]):
        # 30 Hz for 2 s; the clock is the same on both ends, so a latency is positive and small.
        assert z["messages"] >= 40, z
        assert 0.0 < z["p50_ms"] <= z["p99_ms"] < 1000.0, z

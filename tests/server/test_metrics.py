"""``GET /metrics`` on the real server, read back with prometheus-client's own parser."""

from __future__ import annotations

from pathlib import Path

import httpx
from prometheus_client.parser import text_string_to_metric_families

from tests.conftest import ServerProcess


def families(text: str) -> dict[str, object]:
    return {f.name: f for f in text_string_to_metric_families(text)}


def test_metrics_name_every_node_and_count_like_health(server: ServerProcess) -> None:
    server.wait_health(lambda h: h["state"] == "tracking" and h["nodes"]["skin"]["processed"] > 30, 20)
    r = server.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    fams = families(r.text)
    for name in ("handtrack_state", "handtrack_node_rate_hertz", "handtrack_node_processing_seconds",
                 "handtrack_node_processed", "handtrack_node_restarts", "handtrack_node_state", "handtrack_clients",
                 "handtrack_messages_dropped", "handtrack_selector_selected", "handtrack_selector_skin_only"):
        assert name in fams, name
    samples = {(s.name, tuple(sorted(s.labels.items()))): s.value
               for f in fams.values() for s in f.samples}  # type: ignore[attr-defined]
    assert samples[("handtrack_state", (("state", "tracking"),))] == 1.0
    assert samples[("handtrack_node_rate_hertz", (("node", "capture"),))] > 10
    # The histogram counts what the node processed (both read from the same statistics).
    count = samples[("handtrack_node_processing_seconds_count", (("node", "skin"),))]
    inf = samples[("handtrack_node_processing_seconds_bucket", (("le", "+Inf"), ("node", "skin")))]
    processed = samples[("handtrack_node_processed_total", (("node", "skin"),))]
    assert count == inf and abs(processed - count) <= 5 and count > 10
    assert samples[("handtrack_node_processing_seconds_sum", (("node", "skin"),))] > 0
    # Counters only grow.
    later = families(server.get("/metrics").text)
    again = {(s.name, tuple(sorted(s.labels.items()))): s.value
             for f in later.values() for s in f.samples}  # type: ignore[attr-defined]
    assert again[("handtrack_node_processed_total", (("node", "skin"),))] >= processed


def test_metrics_need_the_token_when_reads_are_protected(tmp_path: Path) -> None:
    srv = ServerProcess(tmp_path, {"server": {"token": "metrics-token-for-tests", "protect_reads": True}})
    srv.start()
    try:
        assert httpx.get(srv.base + "/metrics").status_code == 401
        ok = httpx.get(srv.base + "/metrics", headers={"Authorization": "Bearer metrics-token-for-tests"})
        assert ok.status_code == 200 and "handtrack_node_rate_hertz" in ok.text
    finally:
        srv.stop()

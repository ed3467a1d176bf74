"""``GET /metrics``: the graph's figures in the Prometheus text format (prometheus-client).

Nothing is instrumented on the hot path for this: each scrape reads what the graph already
keeps (per-node counters and processing-time histograms, the bus's client figures, the
selector's counts, the health state) through a custom collector.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, HistogramMetricFamily, Metric
from prometheus_client.registry import Collector

from pipeline.engine import HIST_BOUNDS_S
from pipeline.fuse import CAMERA_STATES

router = APIRouter(tags=["health"])

NODE_STATES = ("starting", "ok", "waiting", "error")
GRAPH_STATES = ("starting", "tracking", "waiting", "error")


class GraphCollector(Collector):
    def __init__(self, graph: Any):
        self.graph = graph

    def collect(self) -> Iterator[Metric]:
        g = self.graph
        health = g.health()
        state = GaugeMetricFamily("handtrack_state", "1 for the graph's current health state", labels=["state"])
        for s in GRAPH_STATES:
            state.add_metric([s], 1.0 if health["state"] == s else 0.0)
        yield state

        rate = GaugeMetricFamily("handtrack_node_rate_hertz", "outputs per second over the last 2 s", labels=["node"])
        age = GaugeMetricFamily("handtrack_node_output_age_seconds", "time since the node's last output",
                                labels=["node"])
        nstate = GaugeMetricFamily("handtrack_node_state", "1 for the node's current state", labels=["node", "state"])
        counters = {
            "processed": CounterMetricFamily("handtrack_node_processed", "items processed", labels=["node"]),
            "skipped": CounterMetricFamily("handtrack_node_skipped", "inputs skipped (a newer one was waiting)",
                                           labels=["node"]),
            "errors": CounterMetricFamily("handtrack_node_errors", "failures of the node", labels=["node"]),
            "restarts": CounterMetricFamily("handtrack_node_restarts", "restarts after a failure", labels=["node"]),
            "bad": CounterMetricFamily("handtrack_node_bad_frames", "unusable frames counted and skipped",
                                       labels=["node"]),
        }
        hist = HistogramMetricFamily("handtrack_node_processing_seconds", "time per item in the node",
                                     labels=["node"])
        for stage in g.stages:
            st = stage.stats
            name = stage.name
            rate.add_metric([name], st.hz())
            if st.last_output is not None:
                age.add_metric([name], max(g.clock() - st.last_output, 0.0))
            for s in NODE_STATES:
                nstate.add_metric([name, s], 1.0 if st.state == s else 0.0)
            for key, fam in counters.items():
                fam.add_metric([name], float(getattr(st, key)))
            cum, buckets = 0, []
            for bound, n in zip((*HIST_BOUNDS_S, float("inf")), st.hist_counts, strict=True):
                cum += n
                buckets.append(("+Inf" if bound == float("inf") else repr(bound), float(cum)))
            hist.add_metric([name], buckets, st.hist_sum_s)
        yield from (rate, age, nstate, *counters.values(), hist)

        clients = health["clients"]
        yield GaugeMetricFamily("handtrack_clients", "connected stream readers", value=clients["clients"])
        yield CounterMetricFamily("handtrack_messages_dropped", "messages dropped for readers that fell behind",
                                  value=clients["dropped"])
        yield CounterMetricFamily("handtrack_messages_published", "messages published on the bus",
                                  value=clients["published"])
        cams = health.get("cameras")
        if cams is None:
            sel = CounterMetricFamily("handtrack_selector_selected", "selector outputs by source", labels=["source"])
            for source, n in health["selected"].items():
                sel.add_metric([source], float(n))
            yield sel
            yield CounterMetricFamily("handtrack_selector_skin_only", "positions published with no body-tracker hand "
                                      "to compare with (resting on skin alone)", value=health.get("skin_only", 0))
            return
        # handtrack fuse: per camera, instead of the selector's sources.
        cage = GaugeMetricFamily("handtrack_fuse_camera_age_seconds", "age of the camera's newest report",
                                 labels=["camera"])
        cstate = GaugeMetricFamily("handtrack_fuse_camera_state", "1 for the camera's current state",
                                   labels=["camera", "state"])
        contrib = CounterMetricFamily("handtrack_fuse_camera_contributed", "fused outputs the camera was part of",
                                      labels=["camera"])
        rej = CounterMetricFamily("handtrack_fuse_camera_rejected", "reports outside the gate", labels=["camera"])
        for name, c in cams.items():
            if c["age_s"] is not None:
                cage.add_metric([name], float(c["age_s"]))
            for st_name in CAMERA_STATES:
                cstate.add_metric([name, st_name], 1.0 if c["state"] == st_name else 0.0)
            contrib.add_metric([name], float(c["contributed"]))
            rej.add_metric([name], float(c["rejected"]))
        yield from (cage, cstate, contrib, rej)


@router.get("/metrics", summary="Prometheus metrics (text format): per-node rate, latency, state, counters")
async def metrics(request: Request) -> Response:
    registry = CollectorRegistry(auto_describe=False)
    registry.register(GraphCollector(request.app.state.graph))
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)

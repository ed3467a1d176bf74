"""The benchmark's machinery on a few frames (speed itself is the benchmark's job, not a test's)."""

from __future__ import annotations

import json
from pathlib import Path

from pipeline.bench import baseline_cost, check, floor_cost, report, run_bench, run_case, write
from pipeline.config import Config, apply_patch
from pipeline.sources.synthetic import synth_recording


def test_run_case_times_every_node_and_the_main_path() -> None:
    rec = synth_recording("handover", 8, 0, "qvga")
    frames = [rec.frame(i) for i in range(len(rec))]
    cfg = apply_patch(Config(), {"face": {"detector": {"enabled": True, "every_n_frames": 2}}})
    case = run_case(frames, cfg, "qvga")
    assert {"skeleton", "skin", "selector", "publish", "face_detector"} <= set(case.nodes)
    assert case.graph["p50_ms"] > 0 and case.graph["p99_ms"] >= case.graph["p50_ms"]
    assert 0 < case.searched_fraction <= 1
    assert floor_cost(frames)["p50_ms"] > 0
    assert baseline_cost(frames, Config())["p50_ms"] > 0


def test_bench_result_report_and_targets(tmp_path: Path) -> None:
    result = run_bench(frames_n=4, latency=lambda: {"1": {"p50_ms": 3.0, "p99_ms": 6.0, "messages": 10}})
    text = report(result)
    assert "| ycbcr | on |" in text and "29.42 / 29.87" in text  # next to the original's figures
    assert "floor" in text and "baseline" in text
    names = {t["target"] for t in check(result)}
    assert "VGA prox graph p50 (ms)" in names and "latency p99, 1 client (ms)" in names
    out = tmp_path / "bench.json"
    write(result, out)
    data = json.loads(out.read_text())
    assert data["machine"]["cores"] >= 1 and data["targets"] and data["summary"]["vga"]["baseline_over_graph"] > 1

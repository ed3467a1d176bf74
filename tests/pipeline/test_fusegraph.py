"""FuseNode: broken reports are counted and skipped, the good ones around them still fused."""

from __future__ import annotations

import json
from typing import Any

from pipeline.bus import Bus
from pipeline.config import Config, apply_patch
from pipeline.fusegraph import FuseNode, Tick, ZenohReports, build_fuse_graph


def test_broken_reports_are_counted_and_skipped() -> None:
    cfg = apply_patch(Config(), {"fuse": {"cameras": ["a"]}})
    src = ZenohReports(cfg)
    bus = Bus()
    sub = bus.subscribe(frozenset({"/hand_followed"}), maxsize=None)
    node = FuseNode(src, bus)

    def good(stamp: float) -> bytes:
        return json.dumps({"seq": 1, "stamp": stamp, "frame_id": "base_link",
                           "position": {"x": 0.1, "y": 0.2, "z": 1.0}}).encode()

    batch: list[Any] = [good(1.0), b"[1, 2]", b"not json", b"null", good(1.1)]
    for payload in batch:
        src.inbox.append(("a", payload, 0.0))
    last = node.process(cfg, Tick(1, 0.0))
    assert node.bad == 3
    assert last is not None and last.stamp_s == 1.1 and last.cameras == ("a",)
    msgs = []
    while (text := sub.get_nowait()) is not None:
        msgs.append(json.loads(text))
    assert [m["stamp"] for m in msgs] == [1.0, 1.1]


def test_a_change_of_cameras_subscribes_again_and_anything_else_does_not() -> None:
    # Nothing is opened here: the graph is built, not run; the swap happens at the source's next step.
    cfg = apply_patch(Config(), {"fuse": {"cameras": ["a"]}})
    g = build_fuse_graph(cfg)
    first = g.fuse.source
    g.set_config(apply_patch(cfg, {"fuse": {"gate_m": 0.2}}))
    assert g.fuse.source is first and g.source_stage._pending is None
    g.set_config(apply_patch(cfg, {"fuse": {"cameras": ["a", "b"]}}))
    new = g.source_stage._pending
    assert isinstance(new, ZenohReports) and new is not first and g.fuse.source is new
    assert [c.name for c in new.config.fuse.cameras] == ["a", "b"]

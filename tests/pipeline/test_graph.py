"""The wired graph on a live synthetic source: health states, faults and recovery."""

from __future__ import annotations

import asyncio
import json
import time

import pytest

from pipeline.bus import Bus
from pipeline.config import Config, apply_patch
from pipeline.graph import build_graph
from pipeline.messages import Frame
from pipeline.skin.node import SkinNode
from pipeline.sources.scenes import SyntheticScene
from tests.conftest import until

CFG = apply_patch(Config(), {"source": {"resolution": "qvga"}, "health": {"wait_timeout_s": 0.3}})


class ControlledSource:
    """A synthetic source that a test can stall or break, as a camera does."""

    name = "capture"

    def __init__(self) -> None:
        self.scene = SyntheticScene("handover", "qvga", 1)
        self.i = 0
        self.stalled = False
        self.broken = False
        self.opened = 0

    def open(self) -> None:
        self.opened += 1

    def close(self) -> None:
        pass

    def period_s(self) -> float:
        return 1 / 30

    def read(self) -> Frame:
        while self.stalled:
            time.sleep(0.01)
        if self.broken:
            raise OSError("device unplugged")
        self.i += 1
        return self.scene.render(self.i, stamp_s=time.time())


async def test_tracks_then_waits_when_the_source_stalls_then_recovers() -> None:
    src = ControlledSource()
    bus = Bus()
    sub = bus.subscribe(frozenset({"/hand_followed"}), maxsize=100)
    g = build_graph(CFG, source=src, bus=bus)
    async with g:
        await until(lambda: g.health()["state"] == "tracking")
        src.stalled = True
        await until(lambda: g.health()["state"] == "waiting")
        assert "no frame from the source" in g.health()["reason"]
        # Subscribers are told too, with no position.
        await asyncio.sleep(0.4)
        msgs = []
        while (t := sub.get_nowait()) is not None:
            msgs.append(json.loads(t))
        assert msgs[-1]["state"] == "waiting" and msgs[-1]["position"] is None
        assert "no frame from the source" in msgs[-1]["reason"]
        src.stalled = False
        await until(lambda: g.health()["state"] == "tracking")


async def test_a_dead_source_is_an_error_and_is_reopened() -> None:
    src = ControlledSource()
    g = build_graph(CFG, source=src)
    async with g:
        await until(lambda: g.health()["state"] == "tracking")
        src.broken = True
        await until(lambda: g.health()["state"] == "error")
        assert "device unplugged" in g.health()["reason"]
        src.broken = False
        await until(lambda: g.health()["state"] == "tracking")
        assert g.health()["nodes"]["capture"]["restarts"] >= 1 and src.opened >= 2


async def test_a_failing_skin_node_is_restarted_and_the_graph_recovers(monkeypatch: pytest.MonkeyPatch) -> None:
    g = build_graph(CFG, source=ControlledSource())
    fail = {"on": False}
    original = SkinNode.process

    def flaky(self: SkinNode, *args: object) -> object:
        if fail["on"]:
            raise RuntimeError("boom")
        return original(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(SkinNode, "process", flaky)
    async with g:
        await until(lambda: g.health()["state"] == "tracking")
        fail["on"] = True
        await until(lambda: g.health()["state"] == "error")
        assert g.health()["reason"] == "node skin: RuntimeError: boom"
        fail["on"] = False
        await until(lambda: g.health()["state"] == "tracking")
        assert g.health()["nodes"]["skin"]["restarts"] >= 1
        assert g.health()["nodes"]["capture"]["restarts"] == 0  # the rest of the graph ran on


async def test_source_config_change_swaps_the_source() -> None:
    g = build_graph(CFG)
    async with g:
        await until(lambda: g.slots["frames"].value is not None)
        assert g.slots["frames"].value.shape == (240, 320)
        g.set_config(apply_patch(CFG, {"source": {"resolution": "vga"}}))
        await until(lambda: g.slots["frames"].value.shape == (480, 640))
        await until(lambda: g.health()["state"] == "tracking")


def test_describe_lists_nodes_and_edges() -> None:
    d = build_graph(CFG, source=ControlledSource()).describe()
    names = [n["name"] for n in d["nodes"]]
    assert names[:5] == ["capture", "skeleton", "face_detector", "skin", "selector"]
    assert {"from": "skeleton", "to": "skin", "slot": "joints"} in d["edges"]
    assert {"from": "skin", "to": "selector", "slot": "skin"} in d["edges"]
    assert next(n for n in d["nodes"] if n["name"] == "skin")["off_loop"] is True

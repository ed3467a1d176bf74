from __future__ import annotations

import asyncio
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import Config, apply_patch
from pipeline.offline import track, track_async
from pipeline.recording import Recording, save_recording
from pipeline.sources.synthetic import synth_recording


@pytest.fixture(scope="module")
def rec() -> Recording:
    return synth_recording(frames=60, seed=5)


def test_one_line_per_frame_within_3cm(tmp_path: Path, rec: Recording) -> None:
    src = tmp_path / "r.npz"
    save_recording(rec, src)
    out = tmp_path / "poses.jsonl"
    assert track(src, out, Config()) == 60
    lines = [json.loads(s) for s in out.read_text().splitlines()]
    assert [m["seq"] for m in lines] == list(range(60))
    assert {m["topic"] for m in lines} == {"/hand_followed"}
    assert [m["stamp"] for m in lines] == pytest.approx(list(rec.stamp))
    errs = [np.linalg.norm([m["position"][k] for k in "xyz"] - rec.hand_gt[m["seq"]]) for m in lines]
    assert max(errs) < 0.03


def test_offline_is_deterministic(rec: Recording) -> None:
    short = dataclasses.replace(rec, rgb=rec.rgb[:20], depth=rec.depth[:20], stamp=rec.stamp[:20],
                                skeleton=rec.skeleton[:20] if rec.skeleton is not None else None)
    a = asyncio.run(track_async(short, Config()))
    b = asyncio.run(track_async(short, Config()))
    for m in a + b:
        m.pop("published")  # wall-clock publish time: the one field that may differ
    assert a == b


def test_skin_hidden_offline_is_waiting_with_a_reason(rec: Recording) -> None:
    cfg = apply_patch(Config(), {"skin": {"depth": {"near_m": 4.0, "far_m": 4.5}}})
    msgs = asyncio.run(track_async(rec, cfg))
    assert len(msgs) == 60
    assert all(m["state"] == "waiting" and m["position"] is None for m in msgs)
    assert "skin" in msgs[0]["reason"]

"""Property-based: no configuration patch and no frame, however wrong, does anything but succeed
or fail with a clear, typed error; a refused patch changes nothing."""

from __future__ import annotations

from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.config import Config, ConfigError, apply_patch, config_keys
from pipeline.messages import Frame, frame_problem
from pipeline.skeleton import SkeletonNode
from pipeline.skin.node import SkinNode

KEYS = config_keys()
values = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12), st.floats(allow_nan=True),
                   st.text(max_size=20), st.lists(st.floats(-1e3, 1e3), max_size=4),
                   st.lists(st.integers(-300, 300), max_size=3))


@st.composite
def patches(draw: st.DrawFn) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in draw(st.lists(st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=8)), max_size=4)):
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            node = node.setdefault(p, {}) if isinstance(node.get(p, {}), dict) else {}
        node[parts[-1]] = draw(values)
    return out


@settings(max_examples=300, deadline=None)
@given(patches())
def test_a_patch_is_applied_whole_or_refused_whole(patch: dict[str, Any]) -> None:
    base = Config()
    try:
        new = apply_patch(base, patch)
    except ConfigError as exc:
        assert exc.errors and all(e["loc"] and e["msg"] for e in exc.errors)
    else:
        assert Config.model_validate(new.model_dump()) == new  # a valid result re-validates
    assert base == Config()


dtypes = st.sampled_from([np.uint8, np.uint16, np.float32, np.int64])


@st.composite
def frames(draw: st.DrawFn) -> Frame:
    h, w = draw(st.integers(1, 40)), draw(st.integers(1, 40))
    rgb_shape = draw(st.sampled_from([(h, w, 3), (h, w), (h, w, 4), (h + 1, w, 3)]))
    depth_shape = draw(st.sampled_from([(h, w), (h, w, 1), (w, h)]))
    rgb = np.zeros(rgb_shape, dtype=draw(dtypes))
    depth = np.full(depth_shape, draw(st.integers(0, 6000)), dtype=np.int64).astype(draw(dtypes))
    K = np.array([[draw(st.floats(-100, 600)), 0, w / 2], [0, 300.0, h / 2], [0, 0, 1]])
    skel = draw(st.sampled_from([None, np.full((15, 3), np.nan), np.zeros((14, 3)), np.ones((15, 3))]))
    return Frame(0, draw(st.floats(allow_nan=True)), rgb, depth, K, skel)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames())
def test_bad_frames_are_caught_good_ones_processed(frame: Frame) -> None:
    problem = frame_problem(frame)
    if problem is None:  # then the branches must process it without raising
        cfg = Config()
        joints = SkeletonNode().process(cfg, frame)
        SkinNode().process(cfg, frame, joints)
    else:
        assert isinstance(problem, str) and problem


def test_all_zero_depth_is_a_waiting_frame_not_an_error() -> None:
    frame = Frame(0, 0.0, np.zeros((48, 64, 3), np.uint8), np.zeros((48, 64), np.uint16),
                  np.array([[50.0, 0, 32], [0, 50.0, 24], [0, 0, 1]]), np.full((15, 3), np.nan))
    assert frame_problem(frame) is None
    res = SkinNode().process(Config(), frame, SkeletonNode().process(Config(), frame))
    assert res.object_m is None and "no depth reading" in (res.reason or "")

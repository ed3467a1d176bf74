from __future__ import annotations

import pytest

from pipeline.health import GraphState, Health, IllegalTransition


def test_transitions_and_the_one_illegal_move() -> None:
    now = [0.0]
    h = Health(clock=lambda: now[0])
    assert h.state is GraphState.STARTING
    now[0] = 1.0
    h.transition(GraphState.TRACKING, None)
    assert (h.state, h.since) == (GraphState.TRACKING, 1.0)
    now[0] = 2.0
    h.transition(GraphState.WAITING, "no skin")
    h.transition(GraphState.WAITING, "still no skin")
    assert (h.since, h.reason, h.transitions) == (2.0, "still no skin", 2)
    h.transition(GraphState.ERROR, "node skin: boom")
    h.transition(GraphState.TRACKING, None)
    with pytest.raises(IllegalTransition):
        h.transition(GraphState.STARTING, None)

from __future__ import annotations

import json

from pipeline.bus import Bus


def test_fan_out_filters_topics_and_drops_oldest_for_slow_readers() -> None:
    bus = Bus()
    everything = bus.subscribe(None, maxsize=100)
    hand = bus.subscribe(frozenset({"/hand_followed"}), maxsize=3)
    for i in range(10):
        bus.publish("/hand_followed", {"seq": i})
        bus.publish("/object", {"seq": i})
    assert hand.dropped == 7
    got = [json.loads(hand.get_nowait() or "") ["seq"] for _ in range(3)]
    assert got == [7, 8, 9]  # the newest survive
    assert hand.get_nowait() is None
    assert everything.dropped == 0
    assert bus.stats() == {"clients": 2, "dropped": 7, "published": 20}
    assert bus.latest("/object") == {"seq": 9}
    bus.unsubscribe(hand)
    assert bus.stats()["clients"] == 1 and bus.stats()["dropped"] == 7


def test_message_is_serialised_once_for_all_readers() -> None:
    bus = Bus()
    subs = [bus.subscribe(None, maxsize=2) for _ in range(5)]
    bus.publish("/t", {"a": 1})
    texts = [s.get_nowait() for s in subs]
    assert all(t is texts[0] for t in texts)  # the very same str object


def test_a_tap_gets_every_message_at_once_serialised_once() -> None:
    bus = Bus()
    got: list[tuple[str, str]] = []
    tap = lambda topic, text: got.append((topic, text))  # noqa: E731
    assert not bus.wanted("/head")
    bus.add_tap(tap)
    assert bus.wanted("/head")  # a tap wants everything
    bus.publish("/object", {"seq": 1, "x": 0.5})
    assert got == [("/object", '{"seq":1,"x":0.5}')]
    bus.remove_tap(tap)
    bus.publish("/object", {"seq": 2})
    assert len(got) == 1

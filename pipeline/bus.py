"""Topic fan-out from the graph to any number of readers (WebSocket clients, the offline writer).

Each message is serialised to JSON once, whoever reads it. Every subscriber has its own bounded
queue: when a reader falls behind, its oldest messages are dropped (and counted) so it can never
slow the pipeline or another reader.
"""

from __future__ import annotations

import asyncio
import json
from collections import deque
from collections.abc import Callable
from typing import Any


class Subscription:
    """One reader's queue of serialised messages for a set of topics (None = every topic)."""

    def __init__(self, topics: frozenset[str] | None, maxsize: int | None):
        self.topics = topics
        self._queue: deque[str] = deque(maxlen=maxsize)
        self._ready = asyncio.Event()
        self.dropped = 0
        self.closed = False

    def wants(self, topic: str) -> bool:
        return self.topics is None or topic in self.topics

    def push(self, text: str) -> None:
        if self._queue.maxlen is not None and len(self._queue) == self._queue.maxlen:
            self.dropped += 1  # deque(maxlen) discards the oldest on append
        self._queue.append(text)
        self._ready.set()

    async def get(self) -> str:
        """Next message, oldest first; waits while the queue is empty."""
        await self.wait()
        if not self._queue:
            raise EOFError("subscription closed")
        return self._queue.popleft()

    async def wait(self) -> None:
        """Until a message is queued (or the subscription closes)."""
        while not self._queue and not self.closed:
            self._ready.clear()
            await self._ready.wait()

    def get_nowait(self) -> str | None:
        if not self._queue:
            return None
        return self._queue.popleft()

    def close(self) -> None:
        self.closed = True
        self._ready.set()


class Bus:
    """Latest message per topic plus fan-out to subscribers. Use from the event loop thread only."""

    def __init__(self) -> None:
        self._subs: set[Subscription] = set()
        self._latest: dict[str, dict[str, Any]] = {}
        self.published = 0
        self._dropped_closed = 0
        self.dropped_elsewhere = 0  # drops counted by readers with queues of their own (rosbridge)
        self._taps: list[Callable[[str, str], None]] = []

    def subscribe(self, topics: frozenset[str] | None = None, maxsize: int | None = 8) -> Subscription:
        sub = Subscription(topics, maxsize)
        self._subs.add(sub)
        return sub

    def unsubscribe(self, sub: Subscription) -> None:
        if sub in self._subs:
            self._subs.discard(sub)
            self._dropped_closed += sub.dropped
        sub.close()

    def add_tap(self, tap: Callable[[str, str], None]) -> None:
        """``tap(topic, text)`` is called on every publish, synchronously: for outputs that send at
        once (Zenoh), without a queue and a task wake-up in between."""
        self._taps.append(tap)

    def remove_tap(self, tap: Callable[[str, str], None]) -> None:
        if tap in self._taps:
            self._taps.remove(tap)

    def publish(self, topic: str, msg: dict[str, Any]) -> None:
        self._latest[topic] = msg
        self.published += 1
        text: str | None = None
        for sub in self._subs:
            if sub.wants(topic):
                if text is None:
                    text = json.dumps(msg, separators=(",", ":"), allow_nan=False)
                sub.push(text)
        for tap in self._taps:
            if text is None:
                text = json.dumps(msg, separators=(",", ":"), allow_nan=False)
            tap(topic, text)

    def wanted(self, topic: str) -> bool:
        """Does any reader subscribe to ``topic``? (Publishers skip building what nobody reads.)"""
        return bool(self._taps) or any(sub.wants(topic) for sub in self._subs)

    def latest(self, topic: str) -> dict[str, Any] | None:
        return self._latest.get(topic)

    def topics(self) -> list[str]:
        return sorted(self._latest)

    def stats(self) -> dict[str, int]:
        return {
            "clients": len(self._subs),
            "dropped": self._dropped_closed + self.dropped_elsewhere + sum(s.dropped for s in self._subs),
            "published": self.published,
        }

"""One Zenoh session per process and configuration, shared by whoever needs it.

``handtrack fuse`` both subscribes (the cameras' outputs) and publishes (the fused hand): two
sessions would each try to listen on the configured endpoints and the second would fail, so
both users take the same session, counted, and the last to let go closes it.
"""

from __future__ import annotations

import json
import threading
from typing import Any

_lock = threading.Lock()
_sessions: dict[str, list[Any]] = {}  # key -> [session, users]


def _key(zc: Any) -> str:
    return json.dumps([zc.mode, list(zc.connect), list(zc.listen), zc.multicast_scouting])


def zenoh_config(zc: Any) -> Any:
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(zc.mode))
    c.insert_json5("connect/endpoints", json.dumps(list(zc.connect)))
    c.insert_json5("listen/endpoints", json.dumps(list(zc.listen)))
    c.insert_json5("scouting/multicast/enabled", json.dumps(zc.multicast_scouting))
    return c


def acquire(zc: Any) -> Any:
    """The session for ``zc`` (a ``ZenohConfig``), opened on first use (blocking: call off the
    event loop). Raises ImportError without eclipse-zenoh, zenoh's error for a bad endpoint."""
    import zenoh

    key = _key(zc)
    with _lock:
        entry = _sessions.get(key)
        if entry is None:
            entry = _sessions[key] = [zenoh.open(zenoh_config(zc)), 0]
        entry[1] += 1
        return entry[0]


def release(session: Any) -> None:
    """Give a session back; closed when nobody holds it any more."""
    with _lock:
        for key, entry in list(_sessions.items()):
            if entry[0] is session:
                entry[1] -= 1
                if entry[1] <= 0:
                    del _sessions[key]
                    session.close()
                return

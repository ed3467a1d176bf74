"""A small tf buffer: transforms between named frames over time, composed along the tree.

Enough of tf2 for a recorded or streamed body tracker: frames are nodes, each transform message an
edge (parent -> child at a stamp); a lookup composes the chain between two frames, each edge taken
at the requested time (translation interpolated, rotation normalised-lerped between the two
nearest samples). Frame names are normalised (no leading slash), as tf2 does.
"""

from __future__ import annotations

import bisect
import itertools
import re
from collections import defaultdict, deque
from dataclasses import dataclass, field

import numpy as np

from pipeline.config import JOINT_NAMES
from pipeline.geometry import quat_to_matrix


def norm(frame: str) -> str:
    return frame.lstrip("/")


@dataclass
class _Edge:
    stamps: list[float] = field(default_factory=list)
    t: list[np.ndarray] = field(default_factory=list)
    q: list[np.ndarray] = field(default_factory=list)
    static: bool = False

    def at(self, time_s: float, tolerance_s: float) -> np.ndarray | None:
        """4x4 parent<-child at ``time_s`` (None when no sample lies within ``tolerance_s``)."""
        if not self.stamps:
            return None
        if self.static:
            i = len(self.stamps) - 1
            return _matrix(self.t[i], self.q[i])
        k = bisect.bisect_left(self.stamps, time_s)
        lo, hi = max(k - 1, 0), min(k, len(self.stamps) - 1)
        if self.stamps[hi] < time_s or self.stamps[lo] > time_s or lo == hi:
            j = lo if abs(self.stamps[lo] - time_s) <= abs(self.stamps[hi] - time_s) else hi
            if abs(self.stamps[j] - time_s) > tolerance_s:
                return None
            return _matrix(self.t[j], self.q[j])
        a = (time_s - self.stamps[lo]) / (self.stamps[hi] - self.stamps[lo])
        q0, q1 = self.q[lo], self.q[hi]
        if float(np.dot(q0, q1)) < 0:
            q1 = -q1
        return _matrix((1 - a) * self.t[lo] + a * self.t[hi], (1 - a) * q0 + a * q1)


def _matrix(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(*q)
    m[:3, 3] = t
    return m


class TfBuffer:
    """Transforms by (parent, child) over time; ``lookup(target, source, t)`` gives target<-source."""

    def __init__(self, tolerance_s: float = 0.2):
        self.tolerance_s = tolerance_s
        self._edges: dict[tuple[str, str], _Edge] = {}
        self._adj: dict[str, set[str]] = defaultdict(set)

    def add(self, parent: str, child: str, stamp_s: float, translation: tuple[float, float, float],
            rotation: tuple[float, float, float, float], static: bool = False) -> None:
        parent, child = norm(parent), norm(child)
        e = self._edges.setdefault((parent, child), _Edge(static=static))
        k = bisect.bisect_right(e.stamps, stamp_s)
        e.stamps.insert(k, stamp_s)
        e.t.insert(k, np.asarray(translation, dtype=np.float64))
        e.q.insert(k, np.asarray(rotation, dtype=np.float64))
        self._adj[parent].add(child)
        self._adj[child].add(parent)

    def frames(self) -> set[str]:
        return set(self._adj)

    def _path(self, a: str, b: str) -> list[str] | None:
        prev: dict[str, str | None] = {a: None}
        todo = deque([a])
        while todo:
            n = todo.popleft()
            if n == b:
                path = [n]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])  # type: ignore[arg-type]
                return path[::-1]
            for m in self._adj.get(n, ()):
                if m not in prev:
                    prev[m] = n
                    todo.append(m)
        return None

    def lookup(self, target: str, source: str, time_s: float) -> np.ndarray | None:
        """4x4 transform taking points in ``source`` to ``target`` at ``time_s``, or None."""
        target, source = norm(target), norm(source)
        path = self._path(target, source)
        if path is None:
            return None
        m = np.eye(4)
        for a, b in itertools.pairwise(path):
            if (a, b) in self._edges:
                step = self._edges[(a, b)].at(time_s, self.tolerance_s)
            else:
                inv = self._edges[(b, a)].at(time_s, self.tolerance_s)
                step = None if inv is None else np.linalg.inv(inv)
            if step is None:
                return None
            m = m @ step
        return m

    def point(self, target: str, source: str, time_s: float) -> np.ndarray | None:
        """The origin of ``source`` expressed in ``target`` (a joint's position), or None."""
        m = self.lookup(target, source, time_s)
        return None if m is None else m[:3, 3].copy()


def skeleton_at(tf: TfBuffer, t: float, camera_frame: str, pattern: str, robot: np.ndarray) -> np.ndarray:
    """The 15 joints (NaN where unknown) of the tracked user nearest the robot, in ``camera_frame``."""
    users: set[str] = set()
    rx = re.compile("^" + re.escape(pattern).replace(r"\{joint\}", "(?P<j>[a-z_]+)")
                    .replace(r"\{user\}", "(?P<u>[0-9]+)") + "$")
    for f in tf.frames():
        m = rx.match(f)
        if m and m.group("j") in JOINT_NAMES:
            users.add(m.group("u"))
    best: np.ndarray | None = None
    best_d = np.inf
    for user in sorted(users):
        joints = np.full((15, 3), np.nan)
        for i, name in enumerate(JOINT_NAMES):
            p = tf.point(camera_frame, pattern.format(joint=name, user=user), t)
            if p is not None:
                joints[i] = p
        anchor = joints[JOINT_NAMES.index("torso")]
        if not np.isfinite(anchor).all():
            finite = joints[np.isfinite(joints).all(axis=1)]
            if not len(finite):
                continue
            anchor = finite.mean(axis=0)
        d = float(np.linalg.norm(anchor - robot))
        if d < best_d:
            best, best_d = joints, d
    return best if best is not None else np.full((15, 3), np.nan)

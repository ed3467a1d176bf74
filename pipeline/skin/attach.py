"""Part of a body: the surface a candidate belongs to in the depth image, the floor taken off.

A hand is at the end of an arm, and the arm at a body: the depth image's surface runs from the hand
over the forearm and the shoulders to a torso. A skin-coloured thing standing apart (a ball or a box
on a stand between the person and the robot, a box on the floor) is joined to a person only through
the floor it stands on. Take the floor away and what is left of each is its own surface: a person's
is wider across than a stand and what it holds (``BODY_WIDTH_M``). With no healthy skeleton to say
which arm is whose, that is the evidence left that a candidate is on somebody's body.

The surface is made of the depth image's points (every ``STEP_PX``-th pixel at 640 px width) in
cells of ``VOXEL_M`` (5 cm); cells that touch (26 neighbours) are one surface, so a gap narrower than
a cell (a hole in the depth at a wrist, the thin waist between a hand and its forearm) is bridged and
one wider (the air between a ball on a stand and the person behind it) is not. A surface of fewer
than ``SMALL_CELLS`` cells (a hand seen alone, an arm) is also joined to every other whose cells lie
within ``GAP_M`` of its own: a fist held towards the camera hides its wrist, and the arm and body
seen round it lie 10-20 cm behind its rim. The floor is the plane (RANSAC over the cells) holding
most of them among the planes within ``FLOOR_TILT_DEG`` of level for a camera whose image rows run
level (x right, y down); its cells, and those within ``FLOOR_BAND_M`` above it, are taken off. A
surface partly hidden behind a nearer one, or cut by the image's side, may be wider than it shows: its
width is unknown and nothing on it is judged. Built once per frame, on the first question only; it
costs 10-18 ms of CPU a VGA frame (the whole room's cells), which is why ``hand.attached`` is off by
default.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.skin.clusters import KEY_BITS, voxel_keys

VOXEL_M = 0.05
STEP_PX = 4
GAP_M = 0.20
# A person's surface, seen from any side, is wider across (level, 5-95 % of its cells) than this: the
# shoulders 35-45 cm, a torso seen from the side with its arms 25 cm or more. What a stand holds is
# narrower: the suite's balls and boxes on stands measure 10-29 cm across so (seed 1, 60 episodes).
BODY_WIDTH_M = 0.30
SMALL_CELLS = 150  # a surface of fewer cells (0.375 m^2: less than a person shows) crosses gaps to others
OCCLUDER_M = 0.10  # a surface this much nearer than another beside it on the image hides it there
OCCLUDED_PX = 4  # sampled pixels hidden so (or on the image's side) before a surface's width is unknown
FLOOR_TILT_DEG = 40.0  # the camera looks down (or up) by less than this
FLOOR_BAND_M = 0.06  # the floor's own depth noise and its seam with what stands on it
FLOOR_TRIES = 48
FLOOR_MIN_SHARE = 0.05  # a plane holding fewer cells is no floor in view
_MASK = (1 << KEY_BITS) - 1
# Key offsets of a cell and its 26 neighbours (``clusters.voxel_keys``' layout).
_AROUND = np.array([(dx << (2 * KEY_BITS)) + (dy << KEY_BITS) + dz
                    for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=np.int64)
# Each pair of touching cells once: the 13 of the 26 neighbours whose key is the larger.
_STEPS = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)]


def floor_plane(cen: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, float] | None:
    """The floor among the cell centroids ``cen``: (unit normal pointing up, offset) with
    ``n . p + d`` the height of ``p`` above it; None when no level plane holds ``FLOOR_MIN_SHARE``."""
    n = cen.shape[0]
    if n < 50:
        return None
    picks = rng.integers(0, n, size=(FLOOR_TRIES, 3))
    a, b, c = cen[picks[:, 0]], cen[picks[:, 1]], cen[picks[:, 2]]
    normals = np.cross(b - a, c - a)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-9
    normals[ok] /= norm[ok, None]
    normals[normals[:, 1] > 0] *= -1.0  # up is -y in the camera frame
    level = ok & (-normals[:, 1] >= np.cos(np.radians(FLOOR_TILT_DEG)))
    if not level.any():
        return None
    normals, a = normals[level], a[level]
    offsets = -np.einsum("ij,ij->i", normals, a)
    heights = cen @ normals.T + offsets  # (cells, planes)
    votes = np.count_nonzero(np.abs(heights) <= VOXEL_M / 2, axis=0)
    best = int(np.argmax(votes))
    if votes[best] < FLOOR_MIN_SHARE * n:
        return None
    # Refit on the inliers (least squares through their centroid), so one sample's tilt does not
    # cut a slice off the feet or leave a strip of floor standing.
    inl = cen[np.abs(heights[:, best]) <= VOXEL_M / 2]
    mid = inl.mean(axis=0)
    _, _, vt = np.linalg.svd(inl - mid, full_matrices=False)
    nrm = vt[2] if vt[2][1] < 0 else -vt[2]
    return nrm, float(-nrm @ mid)


class Bodies:
    """The surfaces of one depth image, floor off; ``width_m`` asks how wide a candidate's is."""

    def __init__(self, depth_mm: np.ndarray, K: np.ndarray) -> None:
        self._depth = depth_mm
        self._K = K
        self._keys: np.ndarray | None = None
        self._label: np.ndarray | None = None  # per cell: its surface
        self._keep: np.ndarray | None = None  # per cell: off the floor
        self._flat: np.ndarray | None = None  # per cell: its centroid in the floor's plane
        self._widths: dict[int, float] = {}
        self._unknown: np.ndarray | None = None  # per surface: partly hidden or cut, its width unknown
        self._built = False

    def _build(self) -> None:
        self._built = True
        d = self._depth
        step = max(1, round(STEP_PX * d.shape[1] / 640))
        sub = d[::step, ::step]
        vi, ui = np.nonzero(sub)
        if not vi.size:
            return
        z = sub[vi, ui].astype(np.float64) * 0.001
        K = self._K
        pts = np.stack([(ui * step - K[0, 2]) * z / K[0, 0], (vi * step - K[1, 2]) * z / K[1, 1], z], axis=1)
        keys, inv = np.unique(voxel_keys(pts, VOXEL_M), return_inverse=True)
        n = keys.size
        counts = np.bincount(inv, minlength=n).astype(np.float64)
        cen = np.stack([np.bincount(inv, pts[:, i], minlength=n) for i in range(3)], axis=1) / counts[:, None]
        floor = floor_plane(cen, np.random.default_rng(0))
        up = np.array([0.0, -1.0, 0.0])
        keep = np.ones(n, dtype=bool)
        if floor is not None:
            up, off = floor
            keep = cen @ up + off > FLOOR_BAND_M
        # Touching cells, each pair once, both off the floor: looked up in a dense grid of the kept
        # cells' index (a few MB over the room, a tenth of the cost of searching the sorted keys).
        kept = np.flatnonzero(keep)
        kk = keys[kept]
        ijk = np.stack([(kk >> (2 * KEY_BITS)) & _MASK, (kk >> KEY_BITS) & _MASK, kk & _MASK], axis=1)
        ijk -= ijk.min(axis=0) - 1  # a margin of one cell all round: neighbours never index outside
        dense = np.full(tuple(ijk.max(axis=0) + 2), -1, dtype=np.int32)
        dense[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = kept
        pa, pb = [], []
        for dx, dy, dz in _STEPS:
            nb = dense[ijk[:, 0] + dx, ijk[:, 1] + dy, ijk[:, 2] + dz]
            hit = nb >= 0
            pa.append(kept[hit])
            pb.append(nb[hit])
        a, b = np.concatenate(pa), np.concatenate(pb).astype(np.int64)
        _, label = connected_components(coo_matrix((np.ones(a.size), (a, b)), shape=(n, n)), directed=False)
        size = np.bincount(label[keep], minlength=n)
        small = keep & (size[label] < SMALL_CELLS)
        if small.any():
            # Gaps crossed from every cell of each small surface to the cells of others (not the floor).
            si = np.flatnonzero(small)
            # Only cells within a gap of the small ones' box can be crossed to: the tree holds those.
            lo, hi = cen[si].min(axis=0) - GAP_M, cen[si].max(axis=0) + GAP_M
            others = kept[np.all((cen[kept] >= lo) & (cen[kept] <= hi), axis=1)]
            tree = cKDTree(cen[others])
            near = tree.query_ball_point(cen[si], GAP_M)
            ga = np.repeat(si, [len(x) for x in near])
            gb = others[np.concatenate([np.asarray(x, dtype=np.int64) for x in near])] if ga.size else ga
            cross = label[ga] != label[gb]
            a = np.concatenate([a, ga[cross]])
            b = np.concatenate([b, gb[cross]])
            _, label = connected_components(coo_matrix((np.ones(a.size), (a, b)), shape=(n, n)), directed=False)
        # A surface partly hidden behind a nearer one, or cut by the image's side, may be wider than it
        # shows (a person behind a box on a stand): its width is not judged. On the sampled image, a
        # pixel of it beside (4 neighbours) a pixel of another surface nearer by OCCLUDER_M hides it there.
        grid = np.full(sub.shape, -1, dtype=np.int64)
        grid[vi, ui] = np.where(keep[inv], label[inv], -1)
        zg = sub.astype(np.float64) * 0.001
        hidden = np.zeros(n, dtype=np.int64)
        for first, second, z1, z2 in ((grid[:, :-1], grid[:, 1:], zg[:, :-1], zg[:, 1:]),
                                      (grid[:-1, :], grid[1:, :], zg[:-1, :], zg[1:, :])):
            for mine, other, zm, zo in ((first, second, z1, z2), (second, first, z2, z1)):
                behind = (mine >= 0) & (other >= 0) & (mine != other) & (zo < zm - OCCLUDER_M)
                hidden += np.bincount(mine[behind], minlength=n)
        sides = np.concatenate([grid[:, 0], grid[:, -1]])
        hidden[sides[sides >= 0]] += OCCLUDED_PX
        self._unknown = hidden >= OCCLUDED_PX
        # Each surface's width across, level (asked per surface, when a candidate on it is).
        e1 = np.cross(up, [0.0, 0.0, 1.0])
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.array([1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        self._flat = np.stack([cen @ e1, cen @ np.cross(up, e1)], axis=1)
        self._keys, self._label, self._keep = keys, label, keep

    def _surface_width(self, lab: int) -> float:
        """The 5-95 % extent of a surface's cells along the major axis of their spread in the
        floor's plane."""
        got = self._widths.get(lab)
        if got is None:
            assert self._label is not None and self._keep is not None and self._flat is not None
            q = self._flat[(self._label == lab) & self._keep]
            got = 0.0
            if q.shape[0] >= 3:  # a cell or two: no width to speak of
                q = q - q.mean(axis=0)
                _, v = np.linalg.eigh(q.T @ q)
                along = q @ v[:, 1]
                lo, hi = np.percentile(along, (5, 95))
                got = float(hi - lo)
            self._widths[lab] = got
        return got

    def width_m(self, points: np.ndarray) -> float | None:
        """How wide across (level) the widest surface that ``points`` (camera frame) lie on is;
        None when the image has no depth there, or when one of those surfaces is partly hidden behind
        a nearer one or cut by the image's side (its width unknown)."""
        if not self._built:
            self._build()
        if self._keys is None or self._label is None or self._keep is None:
            return None
        # The points' own cells and those touching them: a point on a cell's boundary may fall either
        # side of it with another rounding of its depth (float32 points against float64 cells).
        k = (np.unique(voxel_keys(np.asarray(points, dtype=np.float64), VOXEL_M))[:, None] + _AROUND[None, :]).ravel()
        pos = np.searchsorted(self._keys, k)
        pos[pos >= self._keys.size] = 0
        cells = np.unique(pos[self._keys[pos] == k])
        found = cells[self._keep[cells]]
        if not found.size:
            return 0.0 if cells.size else None  # on the floor itself, or no depth there
        labels = np.unique(self._label[found])
        if self._unknown is not None and bool(self._unknown[labels].any()):
            return None  # partly hidden or cut by the image's side: as wide as a body, for all we know
        return max(self._surface_width(int(lab)) for lab in labels)

    def apart(self, points: np.ndarray) -> bool:
        """On no surface as wide as a body, the floor taken off (False: nothing to judge)."""
        w = self.width_m(points)
        return w is not None and w < BODY_WIDTH_M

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
seen round it lie 10-20 cm behind its rim. The floor is the plane (RANSAC over the cells, each plane
tried through three points close together on the image) holding most of them among the planes
within ``FLOOR_TILT_DEG`` of level for a camera whose image rows run level (x right, y down); its
cells, and those within ``FLOOR_BAND_M`` above it, are taken off. A surface partly hidden behind a
nearer one, or cut by the image's side, may be wider than it shows: its width is unknown and nothing
on it is judged.

The floor is found once per frame, on the first question; the surfaces only round each candidate
asked about, within ``REGION_M`` (1 m) of its points' box. Cut there, a surface can only look
narrower than it is (or fall apart in two), but a person's shows more than 30 cm across within 1 m
of a hand: the arm, the shoulders. The whole room's cells (8 000-13 000 at
VGA) cost 10-18 ms of CPU a frame; a region's (1 000-3 000), 2-4 ms a question, asked only with no
healthy skeleton and for a candidate the other tests left standing.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from pipeline.skin.clusters import KEY_BITS, components, voxel_keys

VOXEL_M = 0.05
STEP_PX = 4
GAP_M = 0.20
# Surfaces are looked at this far round a candidate (its points' box) only: an arm's length and more,
# so that a hand's own arm and shoulders lie inside.
REGION_M = 1.0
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
FLOOR_SPAN_PX = 6  # a plane tried is through points this many coarse samples (48 px at VGA) apart
FLOOR_MIN_SHARE = 0.05  # a plane holding fewer cells is no floor in view
_MASK = (1 << KEY_BITS) - 1
# Key offsets of a cell and its 26 neighbours (``clusters.voxel_keys``' layout).
_AROUND = np.array([(dx << (2 * KEY_BITS)) + (dy << KEY_BITS) + dz
                    for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=np.int64)
# Each pair of touching cells once: the 13 of the 26 neighbours whose key is the larger.
_STEPS = [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)]


def floor_plane(cen: np.ndarray, samples: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The floor among the cell centroids ``cen``: (unit normal pointing up, offset) with
    ``n . p + d`` the height of ``p`` above it; None when no level plane holds ``FLOOR_MIN_SHARE``.
    The planes tried are through the three points of each of ``samples`` (tries, 3, 3)."""
    n = cen.shape[0]
    if n < 50 or not samples.shape[0]:
        return None
    a, b, c = samples[:, 0], samples[:, 1], samples[:, 2]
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


def _cells(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``VOXEL_M`` cells of points ``pts``: their sorted keys, each point's cell, their centroids."""
    keys, inv = np.unique(voxel_keys(pts, VOXEL_M), return_inverse=True)
    n = keys.size
    counts = np.bincount(inv, minlength=n).astype(np.float64)
    cen = np.stack([np.bincount(inv, pts[:, i], minlength=n) for i in range(3)], axis=1) / counts[:, None]
    return keys, inv, cen


class _Region:
    """The surfaces within a box round one candidate (``REGION_M`` each way), floor off."""

    def __init__(self, keys: np.ndarray, label: np.ndarray, keep: np.ndarray, flat: np.ndarray,
                 unknown: np.ndarray) -> None:
        self.keys, self.label, self.keep, self.flat, self.unknown = keys, label, keep, flat, unknown
        self._widths: dict[int, float] = {}

    def surface_width(self, lab: int) -> float:
        """The 5-95 % extent of a surface's cells along the major axis of their spread in the
        floor's plane."""
        got = self._widths.get(lab)
        if got is None:
            q = self.flat[(self.label == lab) & self.keep]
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
        # The points' own cells and those touching them: a point on a cell's boundary may fall either
        # side of it with another rounding of its depth (float32 points against float64 cells).
        k = (np.unique(voxel_keys(np.asarray(points, dtype=np.float64), VOXEL_M))[:, None] + _AROUND[None, :]).ravel()
        pos = np.searchsorted(self.keys, k)
        pos[pos >= self.keys.size] = 0
        cells = np.unique(pos[self.keys[pos] == k])
        found = cells[self.keep[cells]]
        if not found.size:
            # On the floor itself (within its band), or no depth there: not judged. A hand resting
            # flat on the floor is as thin as the band; a thing standing on it rises above it.
            return None
        labels = np.unique(self.label[found])
        if bool(self.unknown[labels].any()):
            return None  # partly hidden or cut by the image's side: as wide as a body, for all we know
        return max(self.surface_width(int(lab)) for lab in labels)


class Bodies:
    """The surfaces of one depth image, floor off; ``width_m`` asks how wide a candidate's is.

    The floor is found once per frame (on every other sampled pixel); the surfaces only round each
    candidate asked about, within ``REGION_M`` of it: the room's walls and furniture are most of the
    image's cells, and a hand's arm and shoulders lie within reach."""

    def __init__(self, depth_mm: np.ndarray, K: np.ndarray) -> None:
        self._depth = depth_mm
        self._K = K
        self._pts: np.ndarray | None = None  # sampled image: (rows, cols, 3) points, camera frame
        self._valid: np.ndarray | None = None  # sampled image: has depth
        self._off: np.ndarray | None = None  # sampled image: has depth and is off the floor
        self._floor: tuple[np.ndarray, float] | None = None
        self._step = 1
        self._built = False

    def _points_of(self, sub: np.ndarray, step: int) -> np.ndarray:
        v, u = np.mgrid[0:sub.shape[0], 0:sub.shape[1]]
        z = sub.astype(np.float64) * 0.001
        K = self._K
        return np.stack([(u * step - K[0, 2]) * z / K[0, 0], (v * step - K[1, 2]) * z / K[1, 1], z], axis=-1)

    def _build(self) -> None:
        self._built = True
        d = self._depth
        step = self._step = max(1, round(STEP_PX * d.shape[1] / 640))
        sub = d[::step, ::step]
        self._valid = sub > 0
        if not self._valid.any():
            return
        self._pts = self._points_of(sub, step)
        # The floor from the cells of every other sampled pixel: a quarter of the points, and the
        # floor is large (5 % of the cells at least).
        grid, ok = self._pts[::2, ::2], self._valid[::2, ::2]
        _, _, cen = _cells(grid[ok])
        # The planes tried are each through three points close together on the image (a corner and two
        # more FLOOR_SPAN_PX sampled pixels along and down): mostly on one surface, so that a floor
        # showing in a sixth of the image is tried many times over (three cells drawn from the whole
        # image all fall on it once in 200 tries).
        o = FLOOR_SPAN_PX
        samples = np.empty((0, 3, 3))
        if ok.shape[0] > o and ok.shape[1] > o:
            rng = np.random.default_rng(0)
            r = rng.integers(0, ok.shape[0] - o, 4 * FLOOR_TRIES)
            c = rng.integers(0, ok.shape[1] - o, 4 * FLOOR_TRIES)
            three = ok[r, c] & ok[r + o, c] & ok[r, c + o]
            r, c = r[three][:FLOOR_TRIES], c[three][:FLOOR_TRIES]
            samples = np.stack([grid[r, c], grid[r + o, c], grid[r, c + o]], axis=1)
        self._floor = floor_plane(cen, samples)
        self._off = self._valid.copy()
        if self._floor is not None:
            up, off = self._floor
            self._off &= self._pts @ up + off > FLOOR_BAND_M

    def _region(self, points: np.ndarray) -> _Region | None:
        """The surfaces within ``REGION_M`` of ``points``' box."""
        assert self._pts is not None and self._valid is not None and self._off is not None
        lo, hi = points.min(axis=0) - REGION_M, points.max(axis=0) + REGION_M
        # Only the image's window onto the box is looked at (one sampled pixel more all round, for the
        # occluders beside it): the box's corners projected.
        rows, cols = self._valid.shape
        zs = np.array([max(lo[2], 0.05), max(hi[2], 0.05)])
        K, step = self._K, self._step
        us = (K[0, 0] * np.array([lo[0], hi[0]])[:, None] / zs[None, :] + K[0, 2]) / step
        vs = (K[1, 1] * np.array([lo[1], hi[1]])[:, None] / zs[None, :] + K[1, 2]) / step
        c0, c1 = max(0, int(np.floor(us.min())) - 1), min(cols, int(np.ceil(us.max())) + 2)
        r0, r1 = max(0, int(np.floor(vs.min())) - 1), min(rows, int(np.ceil(vs.max())) + 2)
        if c0 >= c1 or r0 >= r1:
            return None
        win = np.s_[r0:r1, c0:c1]
        wpts = self._pts[win]
        inside = self._valid[win] & np.all((wpts >= lo) & (wpts <= hi), axis=-1)
        vi, ui = np.nonzero(inside)
        if not vi.size:
            return None
        keys, inv, cen = _cells(wpts[vi, ui])
        n = keys.size
        up = np.array([0.0, -1.0, 0.0])
        keep = np.ones(n, dtype=bool)
        if self._floor is not None:
            up, off = self._floor
            keep = cen @ up + off > FLOOR_BAND_M
        # Touching cells, each pair once, both off the floor: looked up in a dense grid of the kept
        # cells' index by flat offsets into it.
        kept = np.flatnonzero(keep)
        label = np.arange(n)
        if kept.size:
            kk = keys[kept]
            ijk = np.stack([(kk >> (2 * KEY_BITS)) & _MASK, (kk >> KEY_BITS) & _MASK, kk & _MASK], axis=1)
            ijk -= ijk.min(axis=0) - 1  # a margin of one cell all round: neighbours never index outside
            shape = tuple(ijk.max(axis=0) + 2)
            dense = np.full(shape[0] * shape[1] * shape[2], -1, dtype=np.int32)
            flat = (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]
            dense[flat] = kept
            steps = np.array([(dx * shape[1] + dy) * shape[2] + dz for dx, dy, dz in _STEPS])
            nb = dense[flat[:, None] + steps[None, :]]  # (kept cells, 13)
            hit = nb >= 0
            # Row by row in cell order already: the sparse graph is built as it is stored.
            per = np.zeros(n, dtype=np.int32)
            per[kept] = np.count_nonzero(hit, axis=1)
            indptr = np.concatenate([[0], np.cumsum(per, dtype=np.int32)]).astype(np.int32)
            graph = csr_matrix((np.ones(int(indptr[-1]), dtype=np.int8), nb[hit], indptr), shape=(n, n))
            _, label = connected_components(graph, directed=True, connection="weak")
            size = np.bincount(label[keep], minlength=n)
            small = keep & (size[label] < SMALL_CELLS)
            if small.any():
                # Gaps crossed from every cell of each small surface to the cells of others (not the floor).
                si = np.flatnonzero(small)
                tree = cKDTree(cen[kept], balanced_tree=False, compact_nodes=False)
                near = tree.query_ball_point(cen[si], GAP_M)
                ga = np.repeat(si, [len(x) for x in near])
                gb = kept[np.concatenate([np.asarray(x, dtype=np.int64) for x in near])] if ga.size else ga
                la, lb = label[ga], label[gb]
                cross = la != lb
                if cross.any():
                    # The surfaces joined: components of the (small) graph of surfaces, not of cells.
                    _, joined = components(int(label.max()) + 1, np.stack([la[cross], lb[cross]], axis=1))
                    label = joined[label]
        # A surface partly hidden behind a nearer one, or cut by the image's side, may be wider than it
        # shows (a person behind a box on a stand): its width is not judged. On the sampled image, a
        # pixel of it beside (4 neighbours) a pixel of another surface (off the floor: outside the
        # region, or another surface in it) nearer by OCCLUDER_M hides it there.
        grid = np.where(self._off[win], n, -1)  # n: off the floor, outside the region
        grid[vi, ui] = np.where(keep[inv], label[inv], -1)
        zg = wpts[..., 2]
        hidden = np.zeros(n + 1, dtype=np.int64)
        for first, second, z1, z2 in ((grid[:, :-1], grid[:, 1:], zg[:, :-1], zg[:, 1:]),
                                      (grid[:-1, :], grid[1:, :], zg[:-1, :], zg[1:, :])):
            for mine, other, zm, zo in ((first, second, z1, z2), (second, first, z2, z1)):
                behind = (mine >= 0) & (other >= 0) & (mine != other) & (zo < zm - OCCLUDER_M)
                hidden += np.bincount(mine[behind], minlength=n + 1)
        sides = np.concatenate([grid[:, 0] if c0 == 0 else grid[:0, 0], grid[:, -1] if c1 == cols else grid[:0, 0]])
        hidden[sides[sides >= 0]] += OCCLUDED_PX
        # Each surface's width across, level.
        e1 = np.array([up[1], -up[0], 0.0])  # up x z: level, across the view
        if np.linalg.norm(e1) < 1e-6:
            e1 = np.array([1.0, 0.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.array([up[1] * e1[2] - up[2] * e1[1], up[2] * e1[0] - up[0] * e1[2], up[0] * e1[1] - up[1] * e1[0]])
        flat2 = np.stack([cen @ e1, cen @ e2], axis=1)
        return _Region(keys, label, keep, flat2, hidden[:n] >= OCCLUDED_PX)

    def width_m(self, points: np.ndarray) -> float | None:
        """How wide across (level) the widest surface that ``points`` (camera frame) lie on is, within
        ``REGION_M`` of them; None when the image has no depth there, when they lie on the floor itself
        (within ``FLOOR_BAND_M`` of it), or when one of those surfaces is partly hidden behind a
        nearer one or cut by the image's side (its width unknown)."""
        if not self._built:
            self._build()
        if self._pts is None:
            return None
        points = np.asarray(points, dtype=np.float64)
        if not points.size:
            return None
        region = self._region(points)
        return None if region is None else region.width_m(points)

    def apart(self, points: np.ndarray) -> bool:
        """On no surface as wide as a body, the floor taken off (False: nothing to judge)."""
        w = self.width_m(points)
        return w is not None and w < BODY_WIDTH_M

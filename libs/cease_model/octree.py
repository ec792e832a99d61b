"""Occupancy map of what the cameras saw, with octomap's update rule, written in octomap's binary format.

The map is a bounded voxel grid of log-odds (octomap's sensor model: ``prob_hit``, ``prob_miss``, clamping), updated
by casting a ray from the camera's pose at capture time to every point of a self-filtered cloud (MoveIt's octomap
updater: points beyond ``max_range`` only clear space up to it; a cell hit in a scan is not also cleared by it).
Cells not updated for ``decay_s`` return to unknown, so a person who left the cell is forgotten even where no camera
looks any more. :meth:`OccupancyMap.octomap_binary` writes the known cells as the pruned, maximum-likelihood octree of
octomap's ``writeBinary`` (tree depth 16, :mod:`.octomap_format`), which ``fcl.OcTree`` reads; a test checks it byte
for byte against the octomap library.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .checks import as_finite
from .octomap_format import FREE, KEY_OFFSET, OCCUPIED, morton_keys, octomap_binary_data


def logit(p: float) -> float:
    return float(np.log(p / (1.0 - p)))


@dataclass(frozen=True)
class OctreeParams:
    """MoveIt / octomap parameter names; defaults are octomap's sensor model and a 2 cm map."""

    octomap_resolution: float = 0.02
    max_range: float = 2.5
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamping_min: float = 0.1192
    clamping_max: float = 0.971
    occupancy_threshold: float = 0.5
    decay_s: float = 3.0
    lower: tuple[float, float, float] = (-1.2, -1.4, -0.2)
    upper: tuple[float, float, float] = (1.6, 1.4, 1.4)


@numba.njit(cache=True)
def _clip_segment(o, p, lo, hi):  # pragma: no cover - compiled
    """Parameters ``(t0, t1)`` of the part of ``o + t (p − o)``, ``t ∈ [0, 1]``, inside the box (t0 > t1: none)."""
    t0, t1 = 0.0, 1.0
    for k in range(3):
        d = p[k] - o[k]
        if abs(d) < 1e-12:
            if o[k] < lo[k] or o[k] >= hi[k]:
                return 1.0, 0.0
        else:
            a, b = (lo[k] - o[k]) / d, (hi[k] - o[k]) / d
            if a > b:
                a, b = b, a
            t0, t1 = max(t0, a), min(t1, b)
    return t0, t1


@numba.njit(cache=True)
def _insert_scan(
    logodds, stamp, marks, scan, origin, points, lo, res, shape, max_range, hit, miss, lmin, lmax, now, hits
):  # pragma: no cover - compiled
    """One scan: endpoints first (hit), then every ray's traversed cells (miss) except cells hit in this scan.
    Writes the flat indices of the cells hit to ``hits`` and returns how many."""
    nx, ny, nz = shape
    n_hits = 0
    hi = lo + res * np.array([nx, ny, nz], np.float64)
    occ_mark, free_mark = 2 * scan + 1, 2 * scan
    n = points.shape[0]
    ends = np.empty((n, 3))
    for i in range(n):
        d = points[i] - origin
        dist = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        scale = 1.0 if dist <= max_range else max_range / dist
        ends[i] = origin + d * scale
        if dist <= max_range:
            ix = int(np.floor((points[i, 0] - lo[0]) / res))
            iy = int(np.floor((points[i, 1] - lo[1]) / res))
            iz = int(np.floor((points[i, 2] - lo[2]) / res))
            if 0 <= ix < nx and 0 <= iy < ny and 0 <= iz < nz and marks[ix, iy, iz] != occ_mark:
                marks[ix, iy, iz] = occ_mark
                logodds[ix, iy, iz] = min(logodds[ix, iy, iz] + hit, lmax)
                stamp[ix, iy, iz] = now
                hits[n_hits] = (ix * ny + iy) * nz + iz
                n_hits += 1
    for i in range(n):
        t0, t1 = _clip_segment(origin, ends[i], lo, hi)
        if t0 >= t1:
            continue
        seg = ends[i] - origin
        start = origin + seg * t0
        stop = origin + seg * t1
        cell = np.empty(3, np.int64)
        last = np.empty(3, np.int64)
        step = np.empty(3, np.int64)
        t_max = np.empty(3)
        t_delta = np.empty(3)
        length = np.sqrt(np.sum((stop - start) ** 2))
        for k in range(3):
            cell[k] = min(max(int(np.floor((start[k] - lo[k]) / res)), 0), shape[k] - 1)
            last[k] = min(max(int(np.floor((stop[k] - lo[k]) / res)), 0), shape[k] - 1)
            d = (stop[k] - start[k]) / length if length > 0 else 0.0
            if d > 0:
                step[k] = 1
                t_max[k] = (lo[k] + (cell[k] + 1) * res - start[k]) / d
                t_delta[k] = res / d
            elif d < 0:
                step[k] = -1
                t_max[k] = (lo[k] + cell[k] * res - start[k]) / d
                t_delta[k] = -res / d
            else:
                step[k] = 0
                t_max[k] = np.inf
                t_delta[k] = np.inf
        for _ in range(nx + ny + nz):
            if cell[0] == last[0] and cell[1] == last[1] and cell[2] == last[2]:
                break  # the end cell is the hit (or beyond max_range: octomap leaves it too)
            m = marks[cell[0], cell[1], cell[2]]
            if m != occ_mark and m != free_mark:
                marks[cell[0], cell[1], cell[2]] = free_mark
                logodds[cell[0], cell[1], cell[2]] = max(logodds[cell[0], cell[1], cell[2]] + miss, lmin)
                stamp[cell[0], cell[1], cell[2]] = now
            k = 0
            if t_max[1] < t_max[k]:
                k = 1
            if t_max[2] < t_max[k]:
                k = 2
            if t_max[k] > length:
                break
            cell[k] += step[k]
            t_max[k] += t_delta[k]
            if cell[k] < 0 or cell[k] >= shape[k]:
                break
    return n_hits


class OccupancyMap:
    """The log-odds grid. ``insert`` one scan at a time; export octomap binary for FCL or the occupied centres."""

    def __init__(self, params: OctreeParams = OctreeParams()) -> None:
        self.p = params
        res = params.octomap_resolution
        if not 0.001 <= res <= 1.0:
            raise ValueError(f"octomap_resolution: {res} m outside [0.001, 1]")
        self.index0 = np.floor(np.asarray(params.lower) / res).astype(np.int64)  # aligned with octomap's keys
        self.lo = self.index0 * res
        self.shape = tuple(int(n) for n in np.ceil((np.asarray(params.upper) - self.lo) / res).astype(np.int64))
        self.logodds = np.zeros(self.shape, np.float32)
        self.stamp = np.full(self.shape, -np.inf, np.float64)
        self._marks = np.zeros(self.shape, np.int64)
        self._scan = 0
        self._forgotten_at = -np.inf
        self.hit, self.miss = logit(params.prob_hit), logit(params.prob_miss)
        self.lmin, self.lmax = logit(params.clamping_min), logit(params.clamping_max)
        self.threshold = logit(params.occupancy_threshold)
        # Cells that may be occupied: those occupied when last asked and those hit since. Only a hit can make a
        # cell occupied when misses never raise a cell and cannot reach the threshold from unknown (octomap's
        # defaults); otherwise: the grid.
        only_hits = self.miss <= 0.0 and max(self.miss, self.lmin) < self.threshold
        self._occupied = np.zeros(0, np.int64) if only_hits else None
        self._hits: list[np.ndarray] = []

    def insert(self, origin: np.ndarray, points: np.ndarray, now: float) -> None:
        """Integrate one scan: ``points`` ``(N, 3)`` seen from ``origin`` (the camera centre at capture time)."""
        origin = as_finite("origin", np.asarray(origin, float).reshape(3))
        points = as_finite("points", np.asarray(points, float).reshape(-1, 3))
        self.forget(now)
        self._scan += 1
        hits = np.empty(len(points), np.int64)
        n_hits = _insert_scan(
            self.logodds,
            self.stamp,
            self._marks,
            self._scan,
            origin,
            points,
            self.lo,
            self.p.octomap_resolution,
            self.shape,
            self.p.max_range,
            self.hit,
            self.miss,
            self.lmin,
            self.lmax,
            float(now),
            hits,
        )
        if self._occupied is not None:
            self._hits.append(hits[:n_hits])

    def forget(self, now: float) -> None:
        """Cells not updated for ``decay_s`` become unknown again (checked at most every tenth of ``decay_s``)."""
        if now - self._forgotten_at < 0.1 * self.p.decay_s:
            return
        self._forgotten_at = now
        old = self.stamp < now - self.p.decay_s
        old &= np.isfinite(self.stamp)
        self.logodds[old] = 0.0
        self.stamp[old] = -np.inf
        if self._occupied is not None:
            self._occupied = self._candidates()  # forgotten cells out: the list stays as short as the map is

    def known(self) -> tuple[np.ndarray, np.ndarray]:
        """Grid indices ``(N, 3)`` of the known cells and whether each is occupied (octomap: log-odds ≥ threshold)."""
        flat = np.flatnonzero(np.isfinite(self.stamp))
        return np.stack(np.unravel_index(flat, self.shape), axis=-1), self.logodds.ravel()[flat] >= self.threshold

    def occupied_centres(self) -> np.ndarray:
        """Centres ``(N, 3)`` of the occupied cells."""
        idx, occ = self.known()
        return self.lo + (idx[occ] + 0.5) * self.p.octomap_resolution

    def _candidates(self) -> np.ndarray:
        """The flat indices (ascending) of the occupied cells, from the cells that may be (their list then is
        exactly these)."""
        flat = np.unique(np.concatenate([self._occupied, *self._hits]))
        self._hits = []
        return flat[(self.logodds.ravel()[flat] >= self.threshold) & np.isfinite(self.stamp.ravel()[flat])]

    def occupied_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`occupied_centres` and the cells' Morton codes (what ``octomap_binary(free=False)`` writes),
        without a pass over the grid."""
        if self._occupied is None:
            idx, occ = self.known()
            idx = idx[occ]
        else:
            self._occupied = self._candidates()
            idx = np.stack(np.unravel_index(self._occupied, self.shape), axis=-1)
        return self.lo + (idx + 0.5) * self.p.octomap_resolution, morton_keys(idx + self.index0 + KEY_OFFSET)

    def octomap_binary(self, free: bool = True) -> tuple[bytes, int]:
        """The known cells (``free=False``: the occupied ones only, all a collision check needs) as octomap binary
        tree data (no header) and the tree's node count."""
        idx, occ = self.known()
        if not free:
            idx, occ = idx[occ], occ[occ]
        keys = idx + self.index0 + KEY_OFFSET
        return octomap_binary_data(morton_keys(keys), np.where(occ, OCCUPIED, FREE))

"""Compiled kernels for the planner's hot path: link capsules of one configuration of a revolute-z chain, and the
conservative broad phase that decides which capsules FCL has to check.

A motion planner asks for thousands of single configurations; pinocchio's own forward kinematics is fast, but
reading its placements back into numpy costs ~20 µs per configuration in Python, so the chain is evaluated here
(checked against pinocchio in the tests).
"""

from __future__ import annotations

import copy

import numba
import numpy as np


@numba.njit(cache=True)
def _affine(rot, v, t, out):  # pragma: no cover - compiled
    """``out = rot v + t`` in scalars (a 3 × 3 product through BLAS costs more than the whole chain)."""
    for r in range(3):
        out[r] = rot[r, 0] * v[0] + rot[r, 1] * v[1] + rot[r, 2] * v[2] + t[r]


@numba.njit(cache=True)
def chain_capsules(q, rot0, trans0, parents, cap_joint, cap_a, cap_b, cap_r):  # pragma: no cover - compiled
    """World capsules ``(C, 7)`` of configuration ``q``: joint ``j`` is ``placement_j · Rz(q[j−1])`` after its
    parent (``rot0``/``trans0``: the joints' fixed placements, joint 0 the universe)."""
    nj = rot0.shape[0]
    rot = np.zeros((nj, 3, 3))
    trans = np.zeros((nj, 3))
    local = np.empty((3, 3))
    zero = np.zeros(3)
    for r in range(3):
        rot[0, r, r] = 1.0
    for j in range(1, nj):
        c, s = np.cos(q[j - 1]), np.sin(q[j - 1])
        p = parents[j]
        for r in range(3):
            local[r, 0] = rot0[j, r, 0] * c + rot0[j, r, 1] * s
            local[r, 1] = -rot0[j, r, 0] * s + rot0[j, r, 1] * c
            local[r, 2] = rot0[j, r, 2]
        for col in range(3):
            _affine(rot[p], local[:, col], zero, rot[j, :, col])
        _affine(rot[p], trans0[j], trans[p], trans[j])
    out = np.empty((cap_joint.shape[0], 7))
    for k in range(cap_joint.shape[0]):
        j = cap_joint[k]
        _affine(rot[j], cap_a[k], trans[j], out[k, 0:3])
        _affine(rot[j], cap_b[k], trans[j], out[k, 3:6])
        out[k, 6] = cap_r[k]
    return out


@numba.njit(cache=True)
def _segment_point_distance(a, b, p):  # pragma: no cover - compiled
    """Distance from point ``p`` to segment ``a b``, in scalars (no temporary arrays: it runs per point)."""
    ab0, ab1, ab2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    ap0, ap1, ap2 = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    denom = ab0 * ab0 + ab1 * ab1 + ab2 * ab2
    t = 0.0 if denom < 1e-18 else min(max((ap0 * ab0 + ap1 * ab1 + ap2 * ab2) / denom, 0.0), 1.0)
    d0, d1, d2 = t * ab0 - ap0, t * ab1 - ap1, t * ab2 - ap2
    return np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)


class PointIndex:
    """Points bucketed into cubic blocks (CSR over a dense block grid) for :func:`capsules_near_points`."""

    def __init__(self, points: np.ndarray, reach: float, block: float = 0.08) -> None:
        self.points = np.ascontiguousarray(points, float).reshape(-1, 3)
        self.reach, self.block = float(reach), float(block)
        if len(self.points) == 0:
            self.lo, self.dims = np.zeros(3), np.ones(3, np.int64)
            self.starts = np.zeros(2, np.int64)
            return
        self.lo = self.points.min(axis=0) - 1e-9
        self.dims = (np.floor((self.points.max(axis=0) - self.lo) / block) + 1).astype(np.int64)
        ijk = np.floor((self.points - self.lo) / block).astype(np.int64)
        flat = (ijk[:, 0] * self.dims[1] + ijk[:, 1]) * self.dims[2] + ijk[:, 2]
        order = np.argsort(flat, kind="stable")
        self.points = self.points[order]
        self.starts = np.searchsorted(flat[order], np.arange(int(np.prod(self.dims)) + 1)).astype(np.int64)

    def reaching(self, reach: float) -> PointIndex:
        """The same index (its arrays shared) searched to ``reach``."""
        index = copy.copy(self)
        index.reach = float(reach)
        return index


@numba.njit(cache=True)
def _near_points(a, b, r, points, lo, block, dims, starts):  # pragma: no cover - compiled
    """Whether a point lies within ``r`` of segment ``a b``, visiting only the blocks its grown box covers, and of
    those only the ones that hold points and come that near the segment."""
    i0 = np.empty(3, np.int64)
    i1 = np.empty(3, np.int64)
    for d in range(3):
        i0[d] = max(int(np.floor((min(a[d], b[d]) - r - lo[d]) / block)), 0)
        i1[d] = min(int(np.floor((max(a[d], b[d]) + r - lo[d]) / block)), dims[d] - 1)
        if i0[d] > i1[d]:
            return False
    centre = np.empty(3)
    half = 0.5 * np.sqrt(3.0) * block  # a block whose centre is farther than r + this holds no point within r
    for ix in range(i0[0], i1[0] + 1):
        for iy in range(i0[1], i1[1] + 1):
            for iz in range(i0[2], i1[2] + 1):
                cell = (ix * dims[1] + iy) * dims[2] + iz
                if starts[cell] == starts[cell + 1]:
                    continue
                centre[0], centre[1], centre[2] = (
                    lo[0] + (ix + 0.5) * block,
                    lo[1] + (iy + 0.5) * block,
                    lo[2] + (iz + 0.5) * block,
                )
                if _segment_point_distance(a, b, centre) >= r + half + 1e-9:
                    continue
                for i in range(starts[cell], starts[cell + 1]):
                    if _segment_point_distance(a, b, points[i]) < r:
                        return True
    return False


@numba.njit(cache=True)
def broad_phase(caps, spheres, points, reach, lo, block, dims, starts, boxes, box_pad):  # pragma: no cover
    """Per capsule ``(C, 7)``: −1 if any capsule touches a sphere ``(x, y, z, radius)`` (then all are −1), else
    bit 0: an indexed point within ``radius + reach`` of its axis, bit 1: its box grown by ``box_pad`` overlaps a
    box ``(min_xyz, max_xyz)``. A capsule with no bit set is clear of the map and the boxes."""
    n = caps.shape[0]
    out = np.zeros(n, np.int64)
    for k in range(n):
        a, b = caps[k, 0:3], caps[k, 3:6]
        for i in range(spheres.shape[0]):
            if _segment_point_distance(a, b, spheres[i, 0:3]) < caps[k, 6] + spheres[i, 3]:
                out[:] = -1
                return out
        if points.shape[0] and _near_points(a, b, caps[k, 6] + reach, points, lo, block, dims, starts):
            out[k] |= 1
        r = caps[k, 6] + box_pad
        for i in range(boxes.shape[0]):
            if np.all(np.minimum(a, b) - r <= boxes[i, 3:6]) and np.all(boxes[i, 0:3] <= np.maximum(a, b) + r):
                out[k] |= 2
                break
    return out


_F1, _F2, _F3, _I1 = "float64[::1]", "float64[:, ::1]", "float64[:, :, ::1]", "int64[::1]"
_CHAIN = ", ".join([_F3, _F2, _I1, _I1, _F2, _F2, _F1])
_SCENE = ", ".join([_F2, _F2, "float64", _F1, "float64", _I1, _I1, _F2, "float64"])


# compiled when imported (or loaded from the cache), not at its first call: that comes inside a time-limited plan
@numba.njit(f"Tuple(({_F3}, int64[:, ::1]))({_F2}, {_I1}, {_CHAIN}, {_SCENE}, boolean)", cache=True)
def configurations_broad_phase(
    qs, links, rot0, trans0, parents, cap_joint, cap_a, cap_b, cap_r, spheres, points, reach, lo, block, dims, starts,
    boxes, box_pad, stop
):  # fmt: skip  # pragma: no cover - compiled
    """For each configuration of ``qs`` ``(N, nq)``: the capsules ``links`` of :func:`chain_capsules` ``(N, L, 7)``
    and their :func:`broad_phase` flags ``(N, L)``, in one call; with ``stop``, only up to the first configuration
    with a flag (the rows returned end there: FCL decides it before the rest are worth computing)."""
    n, m = qs.shape[0], links.shape[0]
    caps = np.empty((n, m, 7))
    flags = np.zeros((n, m), np.int64)
    for i in range(n):
        every = chain_capsules(qs[i], rot0, trans0, parents, cap_joint, cap_a, cap_b, cap_r)
        for k in range(m):
            caps[i, k] = every[links[k]]
        flags[i] = broad_phase(caps[i], spheres, points, reach, lo, block, dims, starts, boxes, box_pad)
        if stop and np.any(flags[i]):
            return caps[: i + 1], flags[: i + 1]
    return caps, flags


@numba.njit(cache=True)
def _unit3(v):  # pragma: no cover - compiled
    n = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    out = np.zeros(3)
    if n > 1e-12:
        for i in range(3):
            out[i] = v[i] / max(n, 1e-12)
    return out


@numba.njit(cache=True)
def _cross3(a, b):  # pragma: no cover - compiled
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# compiled when imported (or loaded from the cache), not at its first call: that comes inside a time-limited plan
@numba.njit("Tuple((float64[:, ::1], float64[::1]))(float64[::1])", cache=True)
def capsule_frame(cap):  # pragma: no cover - compiled
    """Rotation whose z axis runs from a capsule's end ``a`` to ``b`` (x from the world x, or y when z is near x),
    and its centre: the pose of FCL's capsule, which lies along its z axis."""
    z = _unit3(cap[3:6] - cap[0:3])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _unit3(_cross3(helper, z))
    y = _cross3(z, x)
    rot = np.empty((3, 3))
    for i in range(3):
        rot[i, 0], rot[i, 1], rot[i, 2] = x[i], y[i], z[i]
    return rot, 0.5 * (cap[0:3] + cap[3:6])

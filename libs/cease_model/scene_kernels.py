"""Compiled kernels of the per-cycle COOS scene (issue 16): distances from points to the arm's capsules, the swept and
worst-case collision tests, occlusion of sight lines by the arm, and the potential SCEs' shrunk cells.

Each is the loop form of a named numpy function (:mod:`cease_model.geometry`, :mod:`cease_model.cpe`,
:func:`cease_model.rig.ray_occluded`, :func:`cease_model.safe_region.spawn_potentials`) with its arithmetic in the
same order — only ``+ − × ÷ √`` and ``floor`` — so the results are the same to the last bit
(``tests/test_coos_equivalence.py``). Compiled on first use and cached on disk; :func:`cease_model.coos_kernels.warm_up`
compiles them all.
"""

from __future__ import annotations

import numba
import numpy as np

_EPS = 1e-12  # geometry._EPS


@numba.njit(cache=True, inline="always")
def _point_segment(px, py, pz, cap):  # pragma: no cover - compiled
    """geometry._point_segment for one point and one capsule row: distance and closest point."""
    ax, ay, az = cap[0], cap[1], cap[2]
    bx, by, bz = cap[3] - ax, cap[4] - ay, cap[5] - az
    s = ((px - ax) * bx + (py - ay) * by + (pz - az) * bz) / max(bx * bx + by * by + bz * bz, _EPS)
    s = min(max(s, 0.0), 1.0)
    cx, cy, cz = ax + s * bx, ay + s * by, az + s * bz
    dx, dy, dz = px - cx, py - cy, pz - cz
    return np.sqrt(dx * dx + dy * dy + dz * dz), cx, cy, cz


@numba.njit(cache=True, inline="always")
def _clearance(px, py, pz, caps):  # pragma: no cover - compiled
    """geometry.capsule_clearance of one point against capsules ``(C, 7)``."""
    best = np.inf
    for c in range(caps.shape[0]):
        d = _point_segment(px, py, pz, caps[c])[0] - caps[c, 6]
        best = min(best, d)
    return best


@numba.njit(cache=True)
def step_clearance(points, caps):  # pragma: no cover - compiled
    """Clearance of points ``(n, K, 3)`` to the capsules of their step ``(n, C, 7)`` → ``(n, K)``."""
    n, k = points.shape[0], points.shape[1]
    out = np.empty((n, k))
    for j in range(n):
        for i in range(k):
            out[j, i] = _clearance(points[j, i, 0], points[j, i, 1], points[j, i, 2], caps[j])
    return out


def point_clearance(points: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """geometry.capsule_clearance of points ``(N, 3)`` against capsules ``(C, 7)`` → ``(N,)``, compiled."""
    points, caps = np.ascontiguousarray(points, dtype=float), np.ascontiguousarray(caps, dtype=float)
    return step_clearance(points.reshape(1, -1, 3), caps.reshape(1, -1, 7))[0]


@numba.njit(cache=True)
def swept_hits(x, x_prev, radius, caps, margin):  # pragma: no cover - compiled
    """cpe.collision_criterion swept from ``x_prev`` to ``x`` (both ``(n, K, 3)``), per-step capsules ``(n, C, 7)``."""
    n, k = x.shape[0], x.shape[1]
    out = np.empty((n, k), np.bool_)
    for j in range(n):
        for i in range(k):
            dx, dy, dz = x[j, i, 0] - x_prev[j, i, 0], x[j, i, 1] - x_prev[j, i, 1], x[j, i, 2] - x_prev[j, i, 2]
            r = radius[i] + 0.5 * np.sqrt(dx * dx + dy * dy + dz * dz)
            mx, my, mz = (
                0.5 * (x[j, i, 0] + x_prev[j, i, 0]),
                0.5 * (x[j, i, 1] + x_prev[j, i, 1]),
                0.5 * (x[j, i, 2] + x_prev[j, i, 2]),
            )
            out[j, i] = _clearance(mx, my, mz, caps[j]) < r + margin
    return out


@numba.njit(cache=True)
def rest_hits(x, v, t, a_max, radius, caps, margin):  # pragma: no cover - compiled
    """cpe.worst_case_criterion's branch for an SCE at rest: clearance of ``x + v t`` minus ``½ a_max t²``."""
    n, k = caps.shape[0], x.shape[0]
    out = np.empty((n, k), np.bool_)
    for j in range(n):
        shrink = 0.5 * a_max * (t[j] * t[j])
        for i in range(k):
            c = _clearance(x[i, 0] + v[i, 0] * t[j], x[i, 1] + v[i, 1] * t[j], x[i, 2] + v[i, 2] * t[j], caps[j])
            out[j, i] = c - shrink < radius[i] + margin
    return out


@numba.njit(cache=True, inline="always")
def _segment_axis_distance(ox, oy, oz, d1x, d1y, d1z, cap):  # pragma: no cover - compiled
    """geometry.segment_segment_distance of the segment ``o → o + d1`` and a capsule row's axis (Ericson, RTCD
    §5.1.9), in scalars and in its order of operations."""
    a = d1x * d1x + d1y * d1y + d1z * d1z
    a_safe = max(a, _EPS)
    d2x, d2y, d2z = cap[3] - cap[0], cap[4] - cap[1], cap[5] - cap[2]
    rx, ry, rz = ox - cap[0], oy - cap[1], oz - cap[2]
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    cc = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    s = min(max((b * f - cc * e) / max(denom, _EPS), 0.0), 1.0) if denom > _EPS else 0.0
    t = (b * s + f) / max(e, _EPS)
    if t < 0.0:
        s = min(max(-cc / a_safe, 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - cc) / a_safe, 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    if e <= _EPS:  # the capsule is a sphere: the segment's closest point to it
        s, t = min(max(-cc / a_safe, 0.0), 1.0), 0.0
    dx = (ox + s * d1x) - (cap[0] + t * d2x)
    dy = (oy + s * d1y) - (cap[1] + t * d2y)
    dz = (oz + s * d1z) - (cap[2] + t * d2z)
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@numba.njit(cache=True)
def occluded_steps(origin, points, caps):  # pragma: no cover - compiled
    """rig.ray_occluded from ``origin (3,)`` to points ``(n, K, 3)`` past per-step capsules ``(n, C, 7)`` → ``(n, K)``
    (geometry.segment_segment_distance, Ericson RTCD §5.1.9, in the same order of operations)."""
    n, k = points.shape[0], points.shape[1]
    out = np.zeros((n, k), np.bool_)
    ox, oy, oz = origin[0], origin[1], origin[2]
    for j in range(n):
        for i in range(k):
            d1x, d1y, d1z = points[j, i, 0] - ox, points[j, i, 1] - oy, points[j, i, 2] - oz
            for c in range(caps.shape[1]):
                if _segment_axis_distance(ox, oy, oz, d1x, d1y, d1z, caps[j, c]) < caps[j, c, 6]:
                    out[j, i] = True
                    break
    return out


@numba.njit(cache=True)
def nearest_on_capsules(points, caps):  # pragma: no cover - compiled
    """For each point ``(M, 3)``, the closest point on the capsule ``(C, 7)`` of nearest surface (first on ties)."""
    out = np.empty((points.shape[0], 3))
    for i in range(points.shape[0]):
        best = np.inf
        for c in range(caps.shape[0]):
            d, cx, cy, cz = _point_segment(points[i, 0], points[i, 1], points[i, 2], caps[c])
            if d - caps[c, 6] < best:
                best = d - caps[c, 6]
                out[i, 0], out[i, 1], out[i, 2] = cx, cy, cz
    return out


@numba.njit(cache=True)
def nearest_capsule(points, caps):  # pragma: no cover - compiled
    """For each point ``(M, 3)``, the clearance to the capsule ``(C, 7)`` of nearest surface and its index (the
    first on ties, as ``np.argmin``; −1 with no capsules)."""
    gap, index = np.full(points.shape[0], np.inf), np.full(points.shape[0], -1)
    for i in range(points.shape[0]):
        for c in range(caps.shape[0]):
            d = _point_segment(points[i, 0], points[i, 1], points[i, 2], caps[c])[0] - caps[c, 6]
            if d < gap[i]:
                gap[i], index[i] = d, c
    return gap, index


@numba.njit(cache=True)
def first_per_voxel(points, voxel):  # pragma: no cover - compiled
    """geometry.first_per_voxel: indices (ascending) of the first point ``(M, 3)`` in each ``voxel`` cube, by an
    open-addressing table of the packed voxel keys."""
    m = len(points)
    size = 1
    while size < 2 * m:
        size *= 2
    used = np.zeros(size, np.bool_)
    keys = np.empty(size, np.int64)
    first = np.empty(m, np.int64)
    count = 0
    for i in range(m):
        packed = np.int64(0)
        for a in range(3):
            key = np.int64(np.floor(points[i, a] / voxel)) + (1 << 20)
            packed = (packed << 21) | key if a else key
        slot = np.int64((np.uint64(packed) * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(33)) & (size - 1)
        while used[slot] and keys[slot] != packed:
            slot = (slot + 1) & (size - 1)
        if not used[slot]:
            used[slot], keys[slot] = True, packed
            first[count] = i
            count += 1
    return first[:count]


@numba.njit(cache=True)
def shrunk_voxel_points(directions, depth, reason, d_max, position, voxel):  # pragma: no cover - compiled
    """safe_region.spawn_potentials' first step: the cells that shrank (reason not SEEN, depth below ``d_max``),
    their boundary points ``pivot + SR · dir``, and which of them come first in their ``voxel`` cube
    (:func:`first_per_voxel`)."""
    m = 0
    cells = np.empty(len(depth), np.int64)
    for c in range(len(depth)):
        if reason[c] != 0 and depth[c] < d_max:
            cells[m] = c
            m += 1
    cells = cells[:m]
    points = np.empty((m, 3))
    for i in range(m):
        for a in range(3):
            points[i, a] = position[a] + directions[cells[i], a] * depth[cells[i]]
    return cells, points, first_per_voxel(points, voxel)


@numba.njit(cache=True, inline="always")
def _segment_clearance(p0x, p0y, p0z, p1x, p1y, p1z, caps):  # pragma: no cover - compiled
    """The least segment-to-axis distance of ``p0 → p1`` minus the capsule's radius over capsules ``(C, 7)``."""
    best = np.inf
    d1x, d1y, d1z = p1x - p0x, p1y - p0y, p1z - p0z
    for c in range(caps.shape[0]):
        best = min(best, _segment_axis_distance(p0x, p0y, p0z, d1x, d1y, d1z, caps[c]) - caps[c, 6])
    return best


@numba.njit(cache=True)
def segment_clearance(seg, caps):  # pragma: no cover - compiled
    """Clearance of segments ``(n, K, 2, 3)`` to the capsules of their step ``(n, C, 7)`` → ``(n, K)``: the least
    segment-to-axis distance minus the capsule's radius (geometry.segment_segment_distance, minimised)."""
    n, k = seg.shape[0], seg.shape[1]
    out = np.empty((n, k))
    for j in range(n):
        for i in range(k):
            p = seg[j, i]
            out[j, i] = _segment_clearance(p[0, 0], p[0, 1], p[0, 2], p[1, 0], p[1, 1], p[1, 2], caps[j])
    return out


@numba.njit(cache=True)
def directed_closing(seg, vel, radius, sigma_x, sigma_v, caps, caps_next, dt, reach):  # pragma: no cover - compiled
    """ssm.directed_speeds of segments ``(K, 2, 3)`` with end velocities ``vel`` → clearance, part's and arm's
    closing speeds ``(K,)`` each, in its order of operations — except for the envelopes out of reach this step,
    whose closing speeds are not computed and given as 0 (what leaves their scale at 1, as theirs would).

    Out of reach: the separation left after the farthest the part may come (``reach = (k_σ, T_r + T_s, a_h, v_max,
    C + Z, T_r + T_s / 2)``: ssm.reach_distance from its fastest end's speed) still allows more than the arm's
    fastest capsule end — clearance changes no faster than either's motion —, with 1 µm/s margins for rounding."""
    k_sigma, horizon, a_h, v_max, cz, t_half = reach
    v_arm = 0.0
    for c in range(caps.shape[0]):
        for e in range(0, 6, 3):
            dx, dy, dz = (
                caps_next[c, e] - caps[c, e],
                caps_next[c, e + 1] - caps[c, e + 1],
                caps_next[c, e + 2] - caps[c, e + 2],
            )
            v_arm = max(v_arm, np.sqrt(dx * dx + dy * dy + dz * dz) / dt)
    k = seg.shape[0]
    d, v_h, v_r = np.empty(k), np.zeros(k), np.zeros(k)
    for i in range(k):
        p, v = seg[i], vel[i]
        d[i] = _segment_clearance(p[0, 0], p[0, 1], p[0, 2], p[1, 0], p[1, 1], p[1, 2], caps)
        v0 = max(
            np.sqrt(v[0, 0] ** 2 + v[0, 1] ** 2 + v[0, 2] ** 2), np.sqrt(v[1, 0] ** 2 + v[1, 1] ** 2 + v[1, 2] ** 2)
        )
        v0 += 1e-6 + k_sigma * sigma_v[i]
        t1 = min(max((v_max - v0) / a_h, 0.0), horizon)
        s_h = v0 * horizon + 0.5 * a_h * t1 * t1 + a_h * t1 * (horizon - t1)
        room = d[i] - radius[i] - s_h - cz - k_sigma * sigma_x[i]
        if room >= t_half * (v_arm + 1e-6) + 1e-6:
            continue
        q0 = (p[0, 0] + v[0, 0] * dt, p[0, 1] + v[0, 1] * dt, p[0, 2] + v[0, 2] * dt)
        q1 = (p[1, 0] + v[1, 0] * dt, p[1, 1] + v[1, 1] * dt, p[1, 2] + v[1, 2] * dt)
        d_h = _segment_clearance(q0[0], q0[1], q0[2], q1[0], q1[1], q1[2], caps)
        d_r = _segment_clearance(p[0, 0], p[0, 1], p[0, 2], p[1, 0], p[1, 1], p[1, 2], caps_next)
        v_h[i], v_r[i] = max((d[i] - d_h) / dt, 0.0), max((d[i] - d_r) / dt, 0.0)
    return d, v_h, v_r

"""Which pixels of a row may see a shape, for the ray caster (:mod:`cease_model.raycast`): conservative column spans,
a pixel wider than the exact sets, so that testing only them renders the very image testing every pixel would."""

from __future__ import annotations

import numba
import numpy as np

_NEAR = 1e-3  # m: a box nearer the camera than this is tested at every pixel of its rectangle


@numba.njit(cache=True, inline="always")
def capsule_row_band(i, rot, fx, fy, cx, cy, k, rr):
    """``(c2, c1, c0)``: in row ``i``, the line of column ``j``'s ray meets the capsule's infinite cylinder of radius²
    ``rr`` (a sphere: the sphere) only where ``c2 j² + c1 j + c0 ≥ 0`` (ray ``D = P + j Q``, not normalised)."""
    pb1, pb2 = (cx - 0.5) / fx, (cy - i - 0.5) / fy
    px = rot[0, 0] + rot[0, 1] * pb1 + rot[0, 2] * pb2
    py = rot[1, 0] + rot[1, 1] * pb1 + rot[1, 2] * pb2
    pz = rot[2, 0] + rot[2, 1] * pb1 + rot[2, 2] * pb2
    qx, qy, qz = -rot[0, 1] / fx, -rot[1, 1] / fx, -rot[2, 1] / fx
    wx, wy, wz, ax, ay, az = k[0], k[1], k[2], -k[3], -k[4], -k[5]  # axis b − a; a from the camera
    if k[9] <= 1e-12:  # a sphere: rr |D|² − |D × a|²
        ux, uy, uz = py * az - pz * ay, pz * ax - px * az, px * ay - py * ax
        vx, vy, vz = qy * az - qz * ay, qz * ax - qx * az, qx * ay - qy * ax
        c2 = rr * (qx * qx + qy * qy + qz * qz) - (vx * vx + vy * vy + vz * vz)
        c1 = 2.0 * (rr * (px * qx + py * qy + pz * qz) - (ux * vx + uy * vy + uz * vz))
        return c2, c1, rr * (px * px + py * py + pz * pz) - (ux * ux + uy * uy + uz * uz)
    # the lines' distance ≤ r: (a · (D × w))² ≤ rr |D × w|², with a · (D × w) = D · (w × a)
    gx, gy, gz = wy * az - wz * ay, wz * ax - wx * az, wx * ay - wy * ax
    ux, uy, uz = py * wz - pz * wy, pz * wx - px * wz, px * wy - py * wx
    vx, vy, vz = qy * wz - qz * wy, qz * wx - qx * wz, qx * wy - qy * wx
    al, be = px * gx + py * gy + pz * gz, qx * gx + qy * gy + qz * gz
    c2 = rr * (vx * vx + vy * vy + vz * vz) - be * be
    c1 = 2.0 * (rr * (ux * vx + uy * vy + uz * vz) - al * be)
    return c2, c1, rr * (ux * ux + uy * uy + uz * uz) - al * al


@numba.njit(cache=True, inline="always")
def row_spans(c2, c1, c0, j0, j1):
    """Columns of ``[j0, j1]`` where ``c2 j² + c1 j + c0 ≥ 0`` may hold, a pixel wider: ranges ``(a, b, c, d)``."""
    jm = max(abs(j0), abs(j1)) + 1.0
    if abs(c2) * jm * jm <= 1e-9 * (abs(c1) * jm + abs(c0)):  # (nearly) linear: no culling
        return j0, j1, 1, 0
    disc = c1 * c1 - 4.0 * c2 * c0
    if disc < 0.0:
        return (j0, j1, 1, 0) if c2 > 0.0 else (1, 0, 1, 0)
    q = -0.5 * (c1 + np.sqrt(disc)) if c1 >= 0.0 else -0.5 * (c1 - np.sqrt(disc))
    r1 = q / c2
    r2 = c0 / q if q != 0.0 else r1
    lo, hi = max(min(r1, r2), j0 - 2.0), min(max(r1, r2), j1 + 2.0)
    if c2 < 0.0:
        return max(j0, int(np.floor(lo)) - 1), min(j1, int(np.ceil(hi)) + 1), 1, 0
    a, b = min(j1, int(np.ceil(lo)) + 1), max(j0, int(np.floor(hi)) - 1)
    return (j0, j1, 1, 0) if b <= a + 1 else (j0, a, b, j1)


@numba.njit(cache=True)
def _hull(pts):  # pragma: no cover - compiled
    """The convex hull of 2-D points ``(n, 2)`` in order (gift wrapping); empty if it does not close."""
    n, start = len(pts), 0
    for r in range(n):
        if pts[r, 0] < pts[start, 0] or (pts[r, 0] == pts[start, 0] and pts[r, 1] < pts[start, 1]):
            start = r
    hull, cur = np.empty((n, 2)), start
    for m in range(n):
        hull[m, 0], hull[m, 1] = pts[cur, 0], pts[cur, 1]
        nxt = -1
        for r in range(n):
            if r == cur:
                continue
            if nxt < 0:
                nxt = r
                continue
            ax, ay = pts[nxt, 0] - pts[cur, 0], pts[nxt, 1] - pts[cur, 1]
            bx, by = pts[r, 0] - pts[cur, 0], pts[r, 1] - pts[cur, 1]
            cross = ax * by - ay * bx
            if cross < 0.0 or (cross == 0.0 and bx * bx + by * by > ax * ax + ay * ay):
                nxt = r
        if nxt < 0 or nxt == start:
            return hull[: m + 1]
        cur = nxt
    return hull[:0]


@numba.njit(cache=True)
def box_row_spans(box, origin, rot, fx, fy, cx, cy, w, h, axial_min):  # pragma: no cover - compiled
    """``(ok, spans (h, 2))``: per row, the columns ``[lo, hi]`` whose rays may hit an axis-aligned box (``lo > hi``:
    none) — the rows of the hull of the image of the box's part in front of ``x = ε``, where every hit lies (the box
    is at least ``d`` away, so a hit is at ``x ≥ d · axial_min > ε``). ``ok`` false: the camera is (nearly) inside."""
    spans = np.empty((h, 2), np.int64)
    for i in range(h):
        spans[i, 0], spans[i, 1] = 1, 0
    dd = 0.0
    for k in range(3):
        gap = max(max(box[k] - origin[k], origin[k] - box[3 + k]), 0.0)
        dd += gap * gap
    if dd < _NEAR * _NEAR:
        return False, spans
    eps = 0.5 * np.sqrt(dd) * axial_min
    q = np.empty((8, 3))  # the corners in the camera frame
    for c in range(8):
        p0 = (box[3] if c & 1 else box[0]) - origin[0]
        p1 = (box[4] if c & 2 else box[1]) - origin[1]
        p2 = (box[5] if c & 4 else box[2]) - origin[2]
        for k in range(3):
            q[c, k] = rot[0, k] * p0 + rot[1, k] * p1 + rot[2, k] * p2
    pts, n = np.empty((20, 2)), 0  # the clipped box's vertices in the image: corners, then edges crossing x = ε
    for c in range(8):
        if q[c, 0] >= eps:
            pts[n, 0], pts[n, 1] = cx - fx * q[c, 1] / q[c, 0], cy - fy * q[c, 2] / q[c, 0]
            n += 1
    for c in range(8):
        for axis in range(3):
            e = c | (1 << axis)
            if e != c and (q[c, 0] >= eps) != (q[e, 0] >= eps):
                s = (eps - q[c, 0]) / (q[e, 0] - q[c, 0])
                y, z = q[c, 1] + s * (q[e, 1] - q[c, 1]), q[c, 2] + s * (q[e, 2] - q[c, 2])
                pts[n, 0], pts[n, 1] = cx - fx * y / eps, cy - fy * z / eps
                n += 1
    if n == 0:
        return True, spans
    hull = _hull(pts[:n])
    if len(hull) == 0:
        return False, spans
    m = len(hull)
    for i in range(h):
        v, umin, umax = i + 0.5, np.inf, -np.inf
        for k in range(m):
            u1, v1, u2, v2 = hull[k, 0], hull[k, 1], hull[(k + 1) % m, 0], hull[(k + 1) % m, 1]
            if v < min(v1, v2) - 1e-3 or v > max(v1, v2) + 1e-3:
                continue
            if abs(v2 - v1) < 1e-9:
                umin, umax = min(umin, min(u1, u2)), max(umax, max(u1, u2))
            else:
                u = u1 + min(max((v - v1) / (v2 - v1), 0.0), 1.0) * (u2 - u1)
                umin, umax = min(umin, u), max(umax, u)
        if umin <= umax:
            spans[i, 0] = int(np.floor(max(umin, -2.0) - 0.5)) - 1
            spans[i, 1] = int(np.ceil(min(umax, w + 2.0) - 0.5)) + 1
    return True, spans

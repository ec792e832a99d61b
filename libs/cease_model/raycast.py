"""Depth rendering by ray casting against capsules (spheres are capsules of zero length) and axis-aligned boxes.

Compiled with numba: each shape is tested only against the pixels of its projected bounding box, and there in each
row only the columns that can see it (:mod:`cease_model.pixel_spans`), so a frame costs in proportion to the pixels
the shapes cover. Depth is along the optical axis (the body-frame x), as a depth camera reports it; 0 where no shape
is hit within ``far``. :func:`noisy_frame` adds the camera's depth noise.
"""

from __future__ import annotations

import numba
import numpy as np

from .camera import PinholeCamera
from .parts import REST_LABEL
from .pixel_spans import box_row_spans, capsule_row_band, row_spans


@numba.njit(cache=True, inline="always")
def _capsule_consts(ox, oy, oz, ax, ay, az, bx, by, bz, r):
    """What a capsule's ray test needs that does not depend on the ray (computed once per capsule and frame)."""
    bax, bay, baz = bx - ax, by - ay, bz - az
    oax, oay, oaz = ox - ax, oy - ay, oz - az
    obx, oby, obz = ox - bx, oy - by, oz - bz
    baba = bax * bax + bay * bay + baz * baz
    baoa = bax * oax + bay * oay + baz * oaz
    oaoa = oax * oax + oay * oay + oaz * oaz
    k0 = baba * oaoa - baoa * baoa - r * r * baba
    ca = oax * oax + oay * oay + oaz * oaz - r * r
    cb = obx * obx + oby * oby + obz * obz - r * r
    return (bax, bay, baz, oax, oay, oaz, obx, oby, obz, baba, baoa, k0, ca, cb)


@numba.njit(cache=True, inline="always")
def _sphere_t(b, c, best):
    """The nearer of ``best`` and the distance along a unit ray to a sphere (``b = (o − centre)·d``)."""
    h = b * b - c
    if h >= 0.0:
        t = -b - np.sqrt(h)
        if 0.0 <= t < best:
            return t
    return best


@numba.njit(cache=True, inline="always")
def _capsule_t(dx, dy, dz, k):
    """Distance along the unit ray ``d`` from the camera to a capsule (``k``: :func:`_capsule_consts`), inf: none."""
    best = np.inf
    bard = k[0] * dx + k[1] * dy + k[2] * dz
    rdoa = dx * k[3] + dy * k[4] + dz * k[5]
    baba, baoa = k[9], k[10]
    k2 = baba - bard * bard
    if k2 > 1e-12:
        k1 = baba * rdoa - baoa * bard
        h = k1 * k1 - k2 * k[11]
        if h >= 0.0:
            t = (-k1 - np.sqrt(h)) / k2
            y = baoa + t * bard
            if 0.0 < y < baba and t >= 0.0:
                best = t
    best = _sphere_t(rdoa, k[12], best)  # the end spheres (centre a, then b)
    return _sphere_t(k[6] * dx + k[7] * dy + k[8] * dz, k[13], best)


@numba.njit(cache=True)
def _box_t(ox, oy, oz, dx, dy, dz, box):
    """Slab test: distance along the ray to an axis-aligned box ``(min_xyz, max_xyz)`` (0 inside), inf: none."""
    tmin, tmax = 0.0, np.inf
    for k in range(3):
        o = ox if k == 0 else (oy if k == 1 else oz)
        d = dx if k == 0 else (dy if k == 1 else dz)
        lo, hi = box[k], box[3 + k]
        if abs(d) < 1e-12:
            if o < lo or o > hi:
                return np.inf
        else:
            t1 = (lo - o) / d
            t2 = (hi - o) / d
            if t1 > t2:
                t1, t2 = t2, t1
            tmin = max(tmin, t1)
            tmax = min(tmax, t2)
            if tmin > tmax:
                return np.inf
    return tmin


_EMPTY_BOXES = np.zeros((0, 6))
_EMPTY_LABELS = np.zeros(0, np.int64)
_NEAR_CLIP = 0.05  # geometry nearer than this to the camera plane is not rendered (a depth camera sees none)


@numba.njit(cache=True)
def _pixel_box(ax, ay, az, bx, by, bz, r, rot, fx, fy, cx, cy, w, h):
    """Pixel rectangle (j0, j1, i0, i1) that contains a capsule's image (ends relative to the camera centre)."""
    # end points in the camera body frame
    qa = (
        rot[0, 0] * ax + rot[1, 0] * ay + rot[2, 0] * az,
        rot[0, 1] * ax + rot[1, 1] * ay + rot[2, 1] * az,
        rot[0, 2] * ax + rot[1, 2] * ay + rot[2, 2] * az,
    )
    qb = (
        rot[0, 0] * bx + rot[1, 0] * by + rot[2, 0] * bz,
        rot[0, 1] * bx + rot[1, 1] * by + rot[2, 1] * bz,
        rot[0, 2] * bx + rot[1, 2] * by + rot[2, 2] * bz,
    )
    x_hi = max(qa[0], qb[0]) + r
    if x_hi < _NEAR_CLIP:
        return 1, 0, 1, 0
    if min(qa[0], qb[0]) - r > _NEAR_CLIP:
        # both end spheres in front: the union of their projected discs bounds the image
        umin, umax, vmin, vmax = np.inf, -np.inf, np.inf, -np.inf
        for q in (qa, qb):
            su, sv = r * fx / (q[0] - r), r * fy / (q[0] - r)
            u, v = cx - fx * q[1] / q[0], cy - fy * q[2] / q[0]
            umin, umax = min(umin, u - su), max(umax, u + su)
            vmin, vmax = min(vmin, v - sv), max(vmax, v + sv)
    else:
        # crossing the near plane: bound y/x and z/x over the capsule's box in the camera frame, x ≥ the clip
        x_lo = max(min(qa[0], qb[0]) - r, _NEAR_CLIP)
        ratios = np.empty(4)
        for k in (1, 2):
            lo, hi = min(qa[k], qb[k]) - r, max(qa[k], qb[k]) + r
            if lo >= 0:
                ratios[2 * k - 2], ratios[2 * k - 1] = lo / x_hi, hi / x_lo
            elif hi <= 0:
                ratios[2 * k - 2], ratios[2 * k - 1] = lo / x_lo, hi / x_hi
            else:
                ratios[2 * k - 2], ratios[2 * k - 1] = lo / x_lo, hi / x_lo
        umin, umax = cx - fx * ratios[1], cx - fx * ratios[0]
        vmin, vmax = cy - fy * ratios[3], cy - fy * ratios[2]
    j0, j1 = max(0, int(np.floor(umin - 1))), min(w - 1, int(np.ceil(umax + 1)))
    i0, i1 = max(0, int(np.floor(vmin - 1))), min(h - 1, int(np.ceil(vmax + 1)))
    return j0, j1, i0, i1


@numba.njit(cache=True)
def _box_pixels(box, origin, rot, fx, fy, cx, cy, w, h):
    """Pixel rectangle (j0, j1, i0, i1) containing a box's image: its corners' (all in front of the camera; else the
    whole image). The image of a convex body in front of the camera is the hull of its corners' images."""
    umin, umax, vmin, vmax = np.inf, -np.inf, np.inf, -np.inf
    for c in range(8):
        p0 = (box[3] if c & 1 else box[0]) - origin[0]
        p1 = (box[4] if c & 2 else box[1]) - origin[1]
        p2 = (box[5] if c & 4 else box[2]) - origin[2]
        x = rot[0, 0] * p0 + rot[1, 0] * p1 + rot[2, 0] * p2
        if x <= _NEAR_CLIP:
            return 0, w - 1, 0, h - 1
        y = rot[0, 1] * p0 + rot[1, 1] * p1 + rot[2, 1] * p2
        z = rot[0, 2] * p0 + rot[1, 2] * p1 + rot[2, 2] * p2
        u, v = cx - fx * y / x, cy - fy * z / x
        umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
    j0, j1 = max(0, int(np.floor(umin - 1))), min(w - 1, int(np.ceil(umax + 1)))
    i0, i1 = max(0, int(np.floor(vmin - 1))), min(h - 1, int(np.ceil(vmax + 1)))
    return j0, j1, i0, i1


@numba.njit(cache=True, error_model="numpy")
def _render(rays_b, axial, origin, rot, fx, fy, cx, cy, far, caps, cap_labels, boxes, box_labels, depth, labels):
    h, w = depth.shape
    ox, oy, oz = origin[0], origin[1], origin[2]
    rx, ry, rz = np.empty((h, w)), np.empty((h, w)), np.empty((h, w))  # the world rays, one plane per axis
    best = np.full((h, w), np.inf)
    for i in range(h):
        for j in range(w):
            b0, b1, b2 = rays_b[i, j, 0], rays_b[i, j, 1], rays_b[i, j, 2]
            rx[i, j] = rot[0, 0] * b0 + rot[0, 1] * b1 + rot[0, 2] * b2
            ry[i, j] = rot[1, 0] * b0 + rot[1, 1] * b1 + rot[1, 2] * b2
            rz[i, j] = rot[2, 0] * b0 + rot[2, 1] * b1 + rot[2, 2] * b2
            labels[i, j] = 0
    # boxes (few, large): in each row of their corners' rectangle (every pixel if a corner is behind the camera), the
    # columns where the image of the box can be
    axial_min = min(axial[0, 0], axial[0, w - 1], axial[h - 1, 0], axial[h - 1, w - 1])
    for n in range(boxes.shape[0]):
        box = boxes[n]
        j0, j1, i0, i1 = _box_pixels(box, origin, rot, fx, fy, cx, cy, w, h)
        ok, spans = box_row_spans(box, origin, rot, fx, fy, cx, cy, w, h, axial_min)
        for i in range(i0, i1 + 1):
            for j in range(max(j0, spans[i, 0]) if ok else j0, (min(j1, spans[i, 1]) if ok else j1) + 1):
                t = _box_t(ox, oy, oz, rx[i, j], ry[i, j], rz[i, j], box)
                if t < best[i, j]:
                    best[i, j] = t
                    labels[i, j] = box_labels[n]
    # capsules: in each row of their projected bounding box, the columns whose ray's line passes near the axis
    for n in range(caps.shape[0]):
        ax, ay, az, bx, by, bz, r = caps[n, 0], caps[n, 1], caps[n, 2], caps[n, 3], caps[n, 4], caps[n, 5], caps[n, 6]
        box = _pixel_box(ax - ox, ay - oy, az - oz, bx - ox, by - oy, bz - oz, r, rot, fx, fy, cx, cy, w, h)
        if box[0] > box[1] or box[2] > box[3]:
            continue
        k = _capsule_consts(ox, oy, oz, ax, ay, az, bx, by, bz, r)
        rr = (r * 1.001 + 1e-6) ** 2  # inflated well past rounding: the band holds every pixel the test hits
        for i in range(box[2], box[3] + 1):
            c2, c1, c0 = capsule_row_band(i, rot, fx, fy, cx, cy, k, rr)
            spans = row_spans(c2, c1, c0, box[0], box[1])
            for s in range(2):
                for j in range(spans[2 * s], spans[2 * s + 1] + 1):
                    t = _capsule_t(rx[i, j], ry[i, j], rz[i, j], k)
                    if t < best[i, j]:
                        best[i, j] = t
                        labels[i, j] = cap_labels[n]
    # distance along the unit ray → depth along the optical axis
    for i in range(h):
        for j in range(w):
            z = best[i, j] * axial[i, j]
            if z > far:
                depth[i, j] = 0.0
                labels[i, j] = 0
            else:
                depth[i, j] = z


def render_depth(
    camera: PinholeCamera,
    rotation: np.ndarray,
    origin: np.ndarray,
    capsules: np.ndarray,
    capsule_labels: np.ndarray,
    boxes: np.ndarray | None = None,
    box_labels: np.ndarray | None = None,
    far: float = 10.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth ``(H, W)`` float32 (0 = no return within ``far``) and label ``(H, W)`` uint16 images.

    ``rotation``/``origin``: camera body frame in the world; ``capsules``: ``(C, 7)``; ``boxes``: ``(B, 6)`` rows
    ``(min_xyz, max_xyz)``. Labels are those of the nearest shape hit, 0 for none.
    """
    depth = np.empty((camera.height, camera.width), np.float32)
    labels = np.empty((camera.height, camera.width), np.uint16)
    boxes = _EMPTY_BOXES if boxes is None else np.ascontiguousarray(boxes, dtype=float)
    box_labels = _EMPTY_LABELS if box_labels is None else np.asarray(box_labels, np.int64)
    _render(
        camera.unit_rays,
        camera.axial,
        np.asarray(origin, dtype=float),
        np.asarray(rotation, dtype=float),
        camera.fx,
        camera.fy,
        camera.cx,
        camera.cy,
        far,
        np.ascontiguousarray(capsules, dtype=float).reshape(-1, 7),
        np.asarray(capsule_labels, np.int64),
        boxes,
        box_labels,
        depth,
        labels,
    )
    return depth, labels


@numba.njit(cache=True)
def noisy_frame(depth, labels, noise, sigma_a, sigma_b, single, near, counts, n_parts):  # pragma: no cover - compiled
    """The frame a camera reports and its ground truth in one pass: ``counts[p − 1]`` += the pixels of label ``p``
    at or beyond ``near`` (``1 ≤ p ≤ len(counts)``; a person's rest, ``REST_LABEL + k``, counts to its first part,
    the Body, ``counts[k · n_parts]``); there depth + ``noise · σ`` (``noise`` empty: none), 0 where that
    falls short of ``near``, with ``σ = float32(z² · sigma_a) / sigma_b`` (float32 if ``single``:
    ``PinholeCamera.depth_noise_factors``, ``depth_noise_sigma`` of the float32 image). The numpy form's arithmetic:
    float32 ``depth ≥ near``, the noise added in float64. (The normals come from numpy: numba's generator draws
    others now and then.)"""
    out = np.zeros(depth.shape, np.float32)
    near32 = np.float32(near)
    for i in range(depth.shape[0]):
        for j in range(depth.shape[1]):
            z = depth[i, j]
            if not z >= near32:
                continue
            lab = labels[i, j]
            if 1 <= lab <= len(counts):
                counts[lab - 1] += 1
            elif 0 <= (lab - REST_LABEL) * n_parts < len(counts):
                counts[(lab - REST_LABEL) * n_parts] += 1
            if noise.size == 0:
                out[i, j] = z
            else:
                sigma = np.float64(np.float32(np.float32(z * z) * sigma_a)) / sigma_b
                if single:  # the float32 quotient (rounding the float64 one gives it: 53 ≥ 2 · 24 + 2 bits)
                    sigma = np.float64(np.float32(sigma))
                noisy = np.float64(z) + np.float64(noise[i, j]) * sigma
                if noisy >= near:
                    out[i, j] = np.float32(noisy)
    return out

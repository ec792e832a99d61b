"""Depth rendering by ray casting against capsules (spheres are capsules of zero length) and axis-aligned boxes.

Compiled with numba: each shape is tested only against the pixels of its projected bounding box, so a frame costs
in proportion to the pixels the shapes cover. Depth is along the optical axis (the body-frame x), as a depth
camera reports it; 0 where no shape is hit within ``far``.
"""

from __future__ import annotations

import numba
import numpy as np

from .camera import PinholeCamera


@numba.njit(cache=True, fastmath=False)
def _capsule_t(ox, oy, oz, dx, dy, dz, ax, ay, az, bx, by, bz, r):
    best = np.inf
    bax, bay, baz = bx - ax, by - ay, bz - az
    oax, oay, oaz = ox - ax, oy - ay, oz - az
    baba = bax * bax + bay * bay + baz * baz
    bard = bax * dx + bay * dy + baz * dz
    baoa = bax * oax + bay * oay + baz * oaz
    rdoa = dx * oax + dy * oay + dz * oaz
    oaoa = oax * oax + oay * oay + oaz * oaz
    k2 = baba - bard * bard
    if k2 > 1e-12:
        k1 = baba * rdoa - baoa * bard
        k0 = baba * oaoa - baoa * baoa - r * r * baba
        h = k1 * k1 - k2 * k0
        if h >= 0.0:
            t = (-k1 - np.sqrt(h)) / k2
            y = baoa + t * bard
            if 0.0 < y < baba and t >= 0.0:
                best = t
    for cx, cy, cz in ((ax, ay, az), (bx, by, bz)):
        ocx, ocy, ocz = ox - cx, oy - cy, oz - cz
        b = ocx * dx + ocy * dy + ocz * dz
        c = ocx * ocx + ocy * ocy + ocz * ocz - r * r
        h = b * b - c
        if h >= 0.0:
            t = -b - np.sqrt(h)
            if 0.0 <= t < best:
                best = t
    return best


@numba.njit(cache=True)
def _box_t(ox, oy, oz, dx, dy, dz, lo, hi):
    tmin, tmax = 0.0, np.inf
    o = (ox, oy, oz)
    d = (dx, dy, dz)
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if o[k] < lo[k] or o[k] > hi[k]:
                return np.inf
        else:
            t1 = (lo[k] - o[k]) / d[k]
            t2 = (hi[k] - o[k]) / d[k]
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
def _render(rays_b, axial, origin, rot, fx, fy, cx, cy, far, caps, cap_labels, boxes, box_labels, depth, labels):
    h, w = depth.shape
    ox, oy, oz = origin[0], origin[1], origin[2]
    rays_w = np.empty((h, w, 3))
    best = np.full((h, w), np.inf)
    for i in range(h):
        for j in range(w):
            for k in range(3):
                rays_w[i, j, k] = (
                    rot[k, 0] * rays_b[i, j, 0] + rot[k, 1] * rays_b[i, j, 1] + rot[k, 2] * rays_b[i, j, 2]
                )
            labels[i, j] = 0
    # boxes (few, large): every pixel
    for n in range(boxes.shape[0]):
        lo, hi = boxes[n, 0:3], boxes[n, 3:6]
        for i in range(h):
            for j in range(w):
                t = _box_t(ox, oy, oz, rays_w[i, j, 0], rays_w[i, j, 1], rays_w[i, j, 2], lo, hi)
                if t < best[i, j]:
                    best[i, j] = t
                    labels[i, j] = box_labels[n]
    # capsules: only the pixels of their projected bounding box
    for n in range(caps.shape[0]):
        ax, ay, az, bx, by, bz, r = caps[n, 0], caps[n, 1], caps[n, 2], caps[n, 3], caps[n, 4], caps[n, 5], caps[n, 6]
        box = _pixel_box(ax - ox, ay - oy, az - oz, bx - ox, by - oy, bz - oz, r, rot, fx, fy, cx, cy, w, h)
        if box[0] > box[1] or box[2] > box[3]:
            continue
        for i in range(box[2], box[3] + 1):
            for j in range(box[0], box[1] + 1):
                dx, dy, dz = rays_w[i, j, 0], rays_w[i, j, 1], rays_w[i, j, 2]
                t = _capsule_t(ox, oy, oz, dx, dy, dz, ax, ay, az, bx, by, bz, r)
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

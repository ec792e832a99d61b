"""Vectorised geometry: rotations, distances between points, segments and capsules, directions on the sphere."""

from __future__ import annotations

import math

import numpy as np

from .scene_kernels import first_per_voxel as _first_per_voxel

_EPS = 1e-12


def _rotation(angle: np.ndarray, axis: int) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` about coordinate ``axis`` (filled in place: no stacking of nine arrays)."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros((*np.shape(c), 3, 3), np.asarray(c).dtype)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., j, j] = c, c
    out[..., i, j], out[..., j, i] = -s, s
    return out


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about z, shape ``(..., 3, 3)``."""
    return _rotation(angle, 2)


def rot_x(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about x, shape ``(..., 3, 3)``."""
    return _rotation(angle, 0)


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about y, shape ``(..., 3, 3)``."""
    return _rotation(angle, 1)


def quaternion(rot: np.ndarray) -> np.ndarray:
    """The unit quaternion ``(x, y, z, w)`` of a rotation matrix ``(3, 3)`` (orthonormal to rounding), in scalar
    arithmetic: scipy's ``Rotation.from_matrix(rot).as_quat()`` to the last bit, twenty times faster."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(rot, dtype=float).tolist()
    trace = m00 + m11 + m22
    decision = (m00, m11, m22, trace)
    choice = max(range(4), key=decision.__getitem__)  # the first largest
    if choice == 0:
        q = (1 - trace + 2 * m00, m10 + m01, m20 + m02, m21 - m12)
    elif choice == 1:
        q = (m10 + m01, 1 - trace + 2 * m11, m21 + m12, m02 - m20)
    elif choice == 2:
        q = (m20 + m02, m21 + m12, 1 - trace + 2 * m22, m10 - m01)
    else:
        q = (m21 - m12, m02 - m20, m10 - m01, 1 + trace)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm])


def rodrigues_rotate(o: np.ndarray, omega: np.ndarray, t: float) -> np.ndarray:
    """Rotate vectors ``o`` about ``omega`` by ``‖omega‖ t`` (Rodrigues' formula, paper eq. state_update, line 2).

    ``o' = cos θ o + (1 − cos θ)(o·r) r + sin θ (r × o)``, ``θ = ‖ω‖ t``, ``r = ω/‖ω‖``; ω = 0 leaves ``o`` unchanged.
    """
    norm = np.linalg.norm(omega, axis=-1, keepdims=True)
    theta = norm * t
    r = np.where(norm > _EPS, omega / np.maximum(norm, _EPS), 0.0)
    cos, sin = np.cos(theta), np.sin(theta)
    return cos * o + (1.0 - cos) * np.sum(o * r, axis=-1, keepdims=True) * r + sin * np.cross(r, o)


def unit(v: np.ndarray) -> np.ndarray:
    """Normalise along the last axis; zero vectors stay zero."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > _EPS, v / np.maximum(n, _EPS), 0.0)


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angular distance (great-circle arc, radians) between direction vectors, broadcast over leading axes."""
    a, b = unit(a), unit(b)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    return np.arctan2(cross, np.sum(a * b, axis=-1))


# Distances work on coordinate components: numpy is slow on broadcast arrays whose last axis has length 3, and the
# component form keeps the long axes innermost (3× faster on the COOS scene).
Components = tuple[np.ndarray, np.ndarray, np.ndarray]


def _split(x: np.ndarray) -> Components:
    return x[..., 0], x[..., 1], x[..., 2]


def _sub(u: Components, v: Components) -> Components:
    return u[0] - v[0], u[1] - v[1], u[2] - v[2]


def _dot(u: Components, v: Components) -> np.ndarray:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _axpy(s: np.ndarray, u: Components, v: Components) -> Components:
    return v[0] + s * u[0], v[1] + s * u[1], v[2] + s * u[2]


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, Components]:
    pc, ac = _split(p), _split(a)
    ab = _sub(_split(b), ac)
    s = np.clip(_dot(_sub(pc, ac), ab) / np.maximum(_dot(ab, ab), _EPS), 0.0, 1.0)
    closest = _axpy(s, ab, ac)
    diff = _sub(pc, closest)
    return np.sqrt(_dot(diff, diff)), closest


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points ``p`` to segments ``[a, b]`` (broadcast) and the closest points on the segments."""
    dist, closest = _point_segment(p, a, b)
    return dist, np.stack(np.broadcast_arrays(*closest), axis=-1)


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Minimum distance between segments ``[p0, p1]`` and ``[q0, q1]`` (broadcast; Ericson, RTCD §5.1.9)."""
    p0c, q0c = _split(p0), _split(q0)
    d1, d2, r = _sub(_split(p1), p0c), _sub(_split(q1), q0c), _sub(p0c, q0c)
    a, e, f, c, b = _dot(d1, d1), _dot(d2, d2), _dot(d2, r), _dot(d1, r), _dot(d1, d2)
    denom = a * e - b * b
    a_safe = np.maximum(a, _EPS)
    s = np.where(denom > _EPS, np.clip((b * f - c * e) / np.maximum(denom, _EPS), 0.0, 1.0), 0.0)
    t = (b * s + f) / np.maximum(e, _EPS)
    # Clamp t to [0, 1] and recompute s for the clamped t.
    s = np.where(t < 0.0, np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / a_safe, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # A degenerate second segment (a point): closest point of the first segment to it.
    point_q = e <= _EPS
    s = np.where(point_q, np.clip(-c / a_safe, 0.0, 1.0), s)
    t = np.where(point_q, 0.0, t)
    diff = _sub(_axpy(s, d1, p0c), _axpy(t, d2, q0c))
    return np.sqrt(_dot(diff, diff))


def capsule_clearance(points: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Signed clearance from points to a set of capsules, minimised over capsules.

    ``points``: ``(..., 3)``; ``caps``: ``(..., C, 7)`` rows ``(a_xyz, b_xyz, radius)`` broadcast against
    ``points[..., None, :]``. Returns ``(...)``: distance to the nearest capsule surface (negative inside).
    """
    dist, _ = _point_segment(points[..., None, :], caps[..., 0:3], caps[..., 3:6])
    return np.min(dist - caps[..., 6], axis=-1, initial=np.inf)


def ray_capsule_distance(origins: np.ndarray, dirs: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Distance along unit rays to the first hit with any capsule (``inf`` where none), closed form.

    ``origins``/``dirs``: ``(..., 3)``; ``caps``: ``(..., C, 7)`` broadcast against ``origins[..., None, :]``.
    Cylinder body by the quadratic in the ray parameter (Quílez's capsule intersection), end caps as spheres.
    Hits behind the origin are ignored.
    """
    o, d = origins[..., None, :], dirs[..., None, :]
    a, b, r = caps[..., 0:3], caps[..., 3:6], caps[..., 6]
    ba, oa = b - a, o - a
    baba = np.sum(ba * ba, -1)
    bard = np.sum(ba * d, -1)
    baoa = np.sum(ba * oa, -1)
    k2 = baba - bard * bard
    k1 = baba * np.sum(oa * d, -1) - baoa * bard
    k0 = baba * np.sum(oa * oa, -1) - baoa * baoa - r * r * baba
    h = k1 * k1 - k2 * k0
    with np.errstate(invalid="ignore", divide="ignore"):
        t_body = (-k1 - np.sqrt(h)) / k2
        y = baoa + t_body * bard
        body_hit = (h >= 0) & (k2 > _EPS) & (y > 0) & (y < baba) & (t_body >= 0)
        # The capsule is the union of its body and two end spheres: the first hit is the nearest of their hits.
        hits = np.where(body_hit, t_body, np.inf)
        for end in (a, b):
            oc = o - end
            bq = np.sum(oc * d, -1)
            hq = bq * bq - (np.sum(oc * oc, -1) - r * r)
            t_end = -bq - np.sqrt(hq)
            hits = np.minimum(hits, np.where((hq >= 0) & (t_end >= 0), t_end, np.inf))
    return np.min(hits, axis=-1, initial=np.inf)


def first_per_voxel(points: np.ndarray, voxel: float) -> np.ndarray:
    """Indices (ascending) of the first point in each ``voxel``-sized cube; coordinates within ±100 km (compiled)."""
    return _first_per_voxel(np.ascontiguousarray(points, dtype=float), float(voxel))

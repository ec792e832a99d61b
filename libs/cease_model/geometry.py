"""Vectorised geometry: rotations, distances between points, segments and capsules, directions on the sphere."""

from __future__ import annotations

import numpy as np

_EPS = 1e-12


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about z, shape ``(..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def rot_y(angle: np.ndarray) -> np.ndarray:
    """Rotation matrices about y, shape ``(..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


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


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance from points ``p`` to segments ``[a, b]`` (broadcast) and the closest points on the segments."""
    ab = b - a
    denom = np.maximum(np.sum(ab * ab, axis=-1, keepdims=True), _EPS)
    s = np.clip(np.sum((p - a) * ab, axis=-1, keepdims=True) / denom, 0.0, 1.0)
    closest = a + s * ab
    diff = p - closest
    return np.sqrt(np.sum(diff * diff, axis=-1)), closest


def segment_segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Minimum distance between segments ``[p0, p1]`` and ``[q0, q1]`` (broadcast; Ericson, RTCD §5.1.9)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.sum(d1 * d1, axis=-1)
    e = np.sum(d2 * d2, axis=-1)
    f = np.sum(d2 * r, axis=-1)
    c = np.sum(d1 * r, axis=-1)
    b = np.sum(d1 * d2, axis=-1)
    denom = a * e - b * b
    s = np.where(denom > _EPS, np.clip((b * f - c * e) / np.maximum(denom, _EPS), 0.0, 1.0), 0.0)
    t = (b * s + f) / np.maximum(e, _EPS)
    # Clamp t to [0, 1] and recompute s for the clamped t.
    s = np.where(t < 0.0, np.clip(-c / np.maximum(a, _EPS), 0.0, 1.0), s)
    s = np.where(t > 1.0, np.clip((b - c) / np.maximum(a, _EPS), 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # A degenerate second segment (a point): closest point of the first segment to it.
    point_q = e <= _EPS
    s = np.where(point_q, np.clip(-c / np.maximum(a, _EPS), 0.0, 1.0), s)
    t = np.where(point_q, 0.0, t)
    diff = (p0 + s[..., None] * d1) - (q0 + t[..., None] * d2)
    return np.linalg.norm(diff, axis=-1)


def capsule_clearance(points: np.ndarray, caps: np.ndarray, points_to: np.ndarray | None = None) -> np.ndarray:
    """Signed clearance from points (or, with ``points_to``, the segments ``points → points_to``) to a set of
    capsules, minimised over capsules.

    ``points``: ``(..., 3)``; ``caps``: ``(..., C, 7)`` rows ``(a_xyz, b_xyz, radius)`` broadcast against
    ``points[..., None, :]``. Returns ``(...)``: distance to the nearest capsule surface (negative inside).
    """
    if points_to is None:
        dist, _ = point_segment_distance(points[..., None, :], caps[..., 0:3], caps[..., 3:6])
    else:
        dist = segment_segment_distance(points[..., None, :], points_to[..., None, :], caps[..., 0:3], caps[..., 3:6])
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

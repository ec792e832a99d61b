"""Depth-image processing for perception: back-projection, robot self-filter, per-part measurements,
safe-region visibility and voxel downsampling. Pure numpy (the self-filter renders the arm with the ray caster).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from .camera import PinholeCamera
from .geometry import first_per_voxel
from .raycast import render_depth
from .safe_region import SafeRegionGrid

if TYPE_CHECKING:
    from .arm import ArmModel


def arm_capsules(arm: ArmModel, q: np.ndarray) -> np.ndarray:
    """The arm's capsules ``(C, 7)`` at one configuration ``q (nq,)`` (checked), read-only and shared by the callers
    in a process that ask for the same ``q`` (in simulation, the sim world and every rig's perception per frame)."""
    q = np.ascontiguousarray(q, dtype=float)
    return _arm_capsules(arm, q.shape, q.tobytes())


@functools.lru_cache(maxsize=8)
def _arm_capsules(arm: ArmModel, shape: tuple[int, ...], q: bytes) -> np.ndarray:
    caps = arm.capsule_segments(np.frombuffer(q).reshape(shape))[0]
    caps.setflags(write=False)
    return caps


def back_project(
    camera: PinholeCamera, depth: np.ndarray, rotation: np.ndarray, centre: np.ndarray, mask: np.ndarray
) -> np.ndarray:
    """World points ``(M, 3)`` of the pixels in ``mask`` (depth along the optical axis) from a camera pose."""
    return centre + _masked_rays(camera.rays, depth, mask) @ rotation.T


@numba.njit(cache=True)
def _masked_rays(rays, depth, mask):  # pragma: no cover - compiled
    """``rays[mask] * depth[mask][:, None]`` in one pass: the body-frame points of the pixels in ``mask``."""
    out = np.empty((np.count_nonzero(mask), 3))
    n = 0
    for i in range(mask.shape[0]):
        for j in range(mask.shape[1]):
            if mask[i, j]:
                z = np.float64(depth[i, j])
                out[n, 0], out[n, 1], out[n, 2] = rays[i, j, 0] * z, rays[i, j, 1] * z, rays[i, j, 2] * z
                n += 1
    return out


def self_filter_mask(
    camera: PinholeCamera,
    depth: np.ndarray,
    rotation: np.ndarray,
    centre: np.ndarray,
    arm_capsules: np.ndarray,
    padding_offset: float = 0.03,
    padding_scale: float = 1.0,
) -> np.ndarray:
    """Pixels that belong to the robot (MoveIt's self filter): the arm model, its capsules padded
    (``radius · padding_scale + padding_offset``), is rendered from the camera pose; a pixel whose measured depth
    lies at or behind the padded arm's surface is the arm's own."""
    padded = arm_capsules.copy()
    padded[:, 6] = padded[:, 6] * padding_scale + padding_offset
    arm_depth, _ = render_depth(camera, rotation, centre, padded, np.ones(len(padded)), far=1e3)
    return (arm_depth > 0) & (depth > 0) & (depth >= arm_depth)


@numba.njit(cache=True)
def _accumulate_parts(depth, labels, usable, rays, rot, centre, lookup, count, s1, s2, sz):  # pragma: no cover
    """Per part slot: pixel count, Σp, Σppᵀ and Σz of the usable pixels' world points (one pass)."""
    h, w = depth.shape
    for i in range(h):
        for j in range(w):
            lab = labels[i, j]
            if not usable[i, j] or lab >= len(lookup):
                continue
            k = lookup[lab]
            if k < 0:
                continue
            z = depth[i, j]
            r0, r1, r2 = rays[i, j, 0], rays[i, j, 1], rays[i, j, 2]
            p = (
                centre[0] + z * (rot[0, 0] * r0 + rot[0, 1] * r1 + rot[0, 2] * r2),
                centre[1] + z * (rot[1, 0] * r0 + rot[1, 1] * r1 + rot[1, 2] * r2),
                centre[2] + z * (rot[2, 0] * r0 + rot[2, 1] * r1 + rot[2, 2] * r2),
            )
            count[k] += 1.0
            sz[k] += z
            for a in range(3):
                s1[k, a] += p[a]
                for b in range(3):
                    s2[k, a, b] += p[a] * p[b]


@dataclass(frozen=True)
class PartMeasurements:
    ids: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    pixels: np.ndarray
    directions: np.ndarray | None = None  # (N, 3) world unit vectors along the limb; zero rows where not seen
    direction_var: np.ndarray | None = None  # (N,) their angular variance (rad²)
    frames_late: int = 0  # the frame measured was this many frames before the one given (a detector's delay)


def part_measurements(
    camera: PinholeCamera,
    depth: np.ndarray,
    labels: np.ndarray,
    usable: np.ndarray,
    rotation: np.ndarray,
    centre: np.ndarray,
    min_pixels: int,
    surface_offset: dict[int, float],
    floor_sigma: float = 0.02,
) -> PartMeasurements:
    """One measurement per part label with at least ``min_pixels`` ``usable`` pixels (images ``(H, W)``).

    Position: the centroid of the part's points pushed ``surface_offset[label]`` further along the viewing ray (the
    camera sees the front surface, the SCE is the part's centre). Covariance: the spread of the points over their
    count, the depth noise along the ray, and a floor ``floor_sigma²`` for the model error.
    """
    ids = np.array(sorted(surface_offset), dtype=np.int64)
    lookup = np.full(int(ids.max(initial=0)) + 1, -1)  # labels past it are nobody's part: the kernel skips them
    lookup[ids] = np.arange(len(ids))
    k = len(ids)
    count, s1, s2, sz = np.zeros(k), np.zeros((k, 3)), np.zeros((k, 3, 3)), np.zeros(k)
    _accumulate_parts(depth, labels, usable, camera.rays, rotation, centre, lookup, count, s1, s2, sz)
    found = count >= max(min_pixels, 2)
    n = np.maximum(count, 1.0)
    sigma_z = camera.depth_noise_sigma(sz / n)
    offset = np.array([surface_offset[int(i)] for i in ids])
    positions, covariances = _part_estimates(n, s1, s2, centre, sigma_z, offset, floor_sigma**2)
    return PartMeasurements(
        ids[found].astype(np.int32), positions[found], covariances[found], count[found].astype(np.int32)
    )


@numba.njit(cache=True)
def _part_estimates(n, s1, s2, centre, sigma_z, offset, floor_var):  # pragma: no cover - compiled
    """Per part slot, from its ``n`` points' sums: the position (the centroid pushed ``offset`` along the viewing
    ray) and the symmetrised covariance (spread / n + σ_z² along the ray + ``floor_var`` I), in numpy's order of
    operations (``ray / max(‖ray‖, 1e-9)``, ``(spread + σ² r rᵀ) + floor``)."""
    k = len(n)
    positions, covariances = np.empty((k, 3)), np.empty((k, 3, 3))
    mean, ray, cov = np.empty(3), np.empty(3), np.empty((3, 3))
    for p in range(k):
        for a in range(3):
            mean[a] = s1[p, a] / n[p]
            ray[a] = mean[a] - centre[a]
        norm = max(np.sqrt(ray[0] * ray[0] + ray[1] * ray[1] + ray[2] * ray[2]), 1e-9)
        var = sigma_z[p] * sigma_z[p]
        for a in range(3):
            ray[a] /= norm
        for a in range(3):
            positions[p, a] = mean[a] + offset[p] * ray[a]
            for b in range(3):
                spread = (s2[p, a, b] / n[p] - mean[a] * mean[b]) / n[p]
                cov[a, b] = (spread + var * ray[a] * ray[b]) + (floor_var if a == b else 0.0)
        for a in range(3):
            for b in range(3):
                covariances[p, a, b] = 0.5 * (cov[a, b] + cov[b, a])
    return positions, covariances


def partial_view_variance(
    pixels: np.ndarray, depth: np.ndarray, radius: np.ndarray, length: np.ndarray, f2: float, gain: float
) -> np.ndarray:
    """Per measurement, the variance (m², per axis) by which a part seen in part misleads its centroid (not in the
    paper; README "Decisions"): a capsule ``length`` tip to tip of ``radius`` covers ``(2r(ℓ − 2r) + πr²) f² / z²``
    pixels at ``depth`` z broadside (``f2``: ``fx · fy``); with ``pixels`` of it seen (fraction ``s ≤ 1``) the
    centroid lies up to ``(1 − s) ℓ / 2`` off the centre, and the standard deviation is ``gain`` of that (0 for a
    compact part, ``length`` 0)."""
    r, ell, z = np.asarray(radius, float), np.asarray(length, float), np.maximum(np.asarray(depth, float), 0.1)
    full = (2.0 * r * np.maximum(ell - 2.0 * r, 0.0) + np.pi * r**2) * f2 / z**2
    seen = np.minimum(np.asarray(pixels, float) / np.maximum(full, 1.0), 1.0)
    return np.where(ell > 0.0, (gain * (1.0 - seen) * ell / 2.0) ** 2, 0.0)


def visible_cells(
    grid: SafeRegionGrid,
    camera: PinholeCamera,
    depth: np.ndarray,
    blocked: np.ndarray,
    rotation: np.ndarray,
    d_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Safe-region cells in the image and the depth seen free along each (DESIGN.md §8.7).

    A cell's direction (from the pivot; the camera's small offset is neglected) is projected into the image; the
    depth seen free is the nearest return in a 3 × 3 patch (``d_max`` where nothing returns, i.e. free to the
    sensor's range). ``blocked`` marks pixels of the robot: they
    return too (the arm hides what is behind it).
    """
    p_cam = grid.directions @ rotation  # world direction into the camera body frame (rotation about the centre)
    return _visible_cells(p_cam, camera.fx, camera.fy, camera.cx, camera.cy, depth, blocked, d_max)


@numba.njit(cache=True)
def _visible_cells(p_cam, fx, fy, cx, cy, depth, blocked, d_max):  # pragma: no cover - compiled
    """:func:`visible_cells` past the rotation, as ``camera.project`` and the numpy patch minimum computed it."""
    h, w = depth.shape
    cells = np.empty(len(p_cam), np.int32)
    free = np.empty(len(p_cam), np.float32)
    n = 0
    for c in range(len(p_cam)):
        x = p_cam[c, 0]
        if not x > 0:
            continue
        u, v = cx - fx * p_cam[c, 1] / x, cy - fy * p_cam[c, 2] / x
        if not (u >= 1 and u < w - 1 and v >= 1 and v < h - 1):
            continue
        ui, vi = int(u), int(v)
        patch = np.inf
        for i in range(vi - 1, vi + 2):
            for j in range(ui - 1, ui + 2):
                z = depth[i, j]
                seen = z if z > 0 else (np.float32(0.0) if blocked[i, j] and z <= 0 else np.float32(np.inf))
                patch = min(patch, np.float64(seen))
        cells[n], free[n] = c, np.float32(min(patch, d_max))
        n += 1
    return cells[:n], free[:n]


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point (the first) per ``voxel``-sized cube."""
    return points[first_per_voxel(points, voxel)] if len(points) else points.reshape(0, 3)


def isolated_points(points: np.ndarray, radius: float, neighbours: int) -> np.ndarray:
    """Which of the points ``(N, 3)`` have fewer than ``neighbours`` others within ``radius``: a radius outlier
    filter's rejects (PCL's RadiusOutlierRemoval) — a surface in a voxel-downsampled cloud has many neighbours, a
    flying pixel or a box edge's noise beyond its padding none. The points are sorted into cubes of side ``radius``;
    each point's neighbours are sought in the 27 cubes around its own (compiled, counting stops at enough)."""
    points = np.asarray(points, float).reshape(-1, 3)
    if len(points) <= neighbours:
        return np.ones(len(points), bool)
    cells = np.floor(points / radius).astype(np.int64)
    cells -= cells.min(axis=0) - 1  # from 1: the cubes around each are in range
    dims = cells.max(axis=0) + 2
    key = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(key, kind="stable")
    isolated = np.empty(len(points), bool)
    isolated[order] = _fewer_within(points[order], key[order], dims[1], dims[2], radius * radius, neighbours)
    return isolated


@numba.njit(cache=True)
def _fewer_within(points, key, ny, nz, r2, neighbours):  # pragma: no cover - compiled
    """Per point (sorted by cube ``key``): at most ``neighbours`` others within ``√r2``. The 9 columns of 3 cubes
    around a point (``dz`` = −1, 0, 1 are consecutive keys) are found by pointers that only move forward."""
    n = len(points)
    out = np.empty(n, np.bool_)
    lo, hi = np.zeros(9, np.int64), np.zeros(9, np.int64)
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        found = -1  # the point itself is found too
        for c in range(9):
            k = key[i] + ((c // 3 - 1) * ny + (c % 3 - 1)) * nz
            while lo[c] < n and key[lo[c]] < k - 1:
                lo[c] += 1
            while hi[c] < n and key[hi[c]] <= k + 1:
                hi[c] += 1
            j = lo[c]
            while j < hi[c] and found < neighbours:
                dx, dy, dz = points[j, 0] - x, points[j, 1] - y, points[j, 2] - z
                if dx * dx + dy * dy + dz * dz <= r2:
                    found += 1
                j += 1
        out[i] = found < neighbours
    return out

"""Depth-image processing for perception: back-projection, robot self-filter, per-part measurements,
safe-region visibility and voxel downsampling. Pure numpy (the self-filter renders the arm with the ray caster).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .camera import PinholeCamera
from .geometry import first_per_voxel
from .raycast import render_depth
from .safe_region import SafeRegionGrid


def back_project(camera: PinholeCamera, depth: np.ndarray, rotation: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """World points ``(H, W, 3)`` of a depth image (depth along the optical axis) from a camera pose."""
    return centre + (camera.rays * depth[..., None]) @ rotation.T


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


@dataclass(frozen=True)
class PartMeasurements:
    ids: np.ndarray
    positions: np.ndarray
    covariances: np.ndarray
    pixels: np.ndarray


def part_measurements(
    camera: PinholeCamera,
    points: np.ndarray,
    depth: np.ndarray,
    labels: np.ndarray,
    usable: np.ndarray,
    centre: np.ndarray,
    min_pixels: int,
    surface_offset: dict[int, float],
    floor_sigma: float = 0.02,
) -> PartMeasurements:
    """One measurement per label with at least ``min_pixels`` usable pixels.

    Position: the centroid of the part's points pushed ``surface_offset[label]`` further along the viewing ray (the
    camera sees the front surface, the SCE is the part's centre). Covariance: the spread of the points over their
    count, the depth noise along the ray, and a floor ``floor_sigma²`` for the model error.
    """
    ids, positions, covs, pixels = [], [], [], []
    lab = labels[usable]
    pts = points[usable]
    z = depth[usable]
    for label in np.unique(lab):
        if label == 0 or label not in surface_offset:
            continue
        sel = lab == label
        n = int(sel.sum())
        if n < min_pixels:
            continue
        p = pts[sel]
        mean = p.mean(axis=0)
        ray = mean - centre
        ray /= np.linalg.norm(ray)
        sigma_z = float(camera.depth_noise_sigma(np.median(z[sel])))
        spread = np.cov(p.T) / n if n > 3 else np.zeros((3, 3))
        cov = spread + sigma_z**2 * np.outer(ray, ray) + floor_sigma**2 * np.eye(3)
        ids.append(int(label))
        positions.append(mean + surface_offset[int(label)] * ray)
        covs.append(0.5 * (cov + cov.T))
        pixels.append(n)
    k = len(ids)
    return PartMeasurements(
        np.array(ids, np.int32),
        np.array(positions, float).reshape(k, 3),
        np.array(covs, float).reshape(k, 3, 3),
        np.array(pixels, np.int32),
    )


def visible_cells(
    grid: SafeRegionGrid,
    camera: PinholeCamera,
    depth: np.ndarray,
    blocked: np.ndarray,
    rotation: np.ndarray,
    d_max: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Safe-region cells in the image and the depth seen free along each (DESIGN.md §8.7).

    A cell's direction (from the pivot; the camera's small offset is neglected) is projected into the image; the depth seen free is the nearest return in a 3 × 3 patch
    (``d_max`` where nothing returns, i.e. free to the sensor's range). ``blocked`` marks pixels of the robot: they
    return too (the arm hides what is behind it).
    """
    p_cam = grid.directions @ rotation  # world direction into the camera body frame (rotation about the centre)
    u, v, x = camera.project(p_cam)
    inside = (x > 0) & (u >= 1) & (u < camera.width - 1) & (v >= 1) & (v < camera.height - 1)
    cells = np.flatnonzero(inside)
    ui, vi = u[cells].astype(int), v[cells].astype(int)
    d = np.where(depth > 0, depth, np.inf)
    d = np.where(blocked & (depth <= 0), 0.0, d)
    patch = np.full(len(cells), np.inf)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            patch = np.minimum(patch, d[vi + di, ui + dj])
    return cells.astype(np.int32), np.minimum(patch, d_max).astype(np.float32)


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point (the first) per ``voxel``-sized cube."""
    return points[first_per_voxel(points, voxel)] if len(points) else points.reshape(0, 3)

"""Safe region with potential obstacles (paper §IV-C-2): a per-rig spherical grid of depths known free.

``SR⁰ = d_max`` everywhere; unseen cells shrink radially (``T_sc``) and laterally (``T_se``, the arc-length
neighbourhood rule); seen cells reset to the depth seen free (``T_s``). Each update records why a cell shrank, and
shrunk cells within reach of the arm spawn potential SCEs aimed at it (DESIGN.md §8.8).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.spatial import cKDTree

from .checks import as_finite, check_positive
from .geometry import (
    angle_between,
    ray_capsule_distance,
    unit,
)
from .rig import RigGeometry
from .sce import SCEs, isotropic_cov
from .scene_kernels import nearest_on_capsules, shrunk_voxel_points, step_clearance

SEEN, RADIAL, LATERAL = 0, 1, 2  # why a cell has its depth after an update


def neighbourhoods(dirs: np.ndarray, max_angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each direction, the directions within ``max_angle`` (itself first, then by angle, ties by index) as CSR
    arrays ``(neighbours, angles, starts)``; candidate pairs from a k-d tree on the unit sphere (chord
    ``2 sin(θ/2)``), so the cost grows with the neighbours, not with the square of the cells."""
    n = len(dirs)
    pairs = cKDTree(dirs).query_pairs(2 * np.sin((max_angle + 1e-9) / 2), output_type="ndarray")
    i = np.concatenate([np.arange(n), pairs[:, 0], pairs[:, 1]])
    j = np.concatenate([np.arange(n), pairs[:, 1], pairs[:, 0]])
    angle = angle_between(dirs[i], dirs[j])
    angle[:n] = 0.0
    ok = angle <= max_angle + 1e-12
    i, j, angle = i[ok], j[ok], angle[ok]
    order = np.lexsort((j, angle, i))
    counts = np.bincount(i, minlength=n)
    return j[order], angle[order], np.concatenate([[0], np.cumsum(counts)[:-1]])


Neighbourhoods = Callable[[np.ndarray, float], tuple[np.ndarray, np.ndarray, np.ndarray]]
_builder: list[Neighbourhoods] = [neighbourhoods]  # what grids build their lists with (:func:`use_neighbourhoods`)


def use_neighbourhoods(build: Neighbourhoods) -> None:
    """Build grids' neighbour lists with ``build``: :func:`neighbourhoods` or something giving the same arrays (a
    cache of them, e.g. ``cease_runtime.grid_cache``; this module does no I/O)."""
    _builder[0] = build


@dataclass(frozen=True)
class SafeRegionGrid:
    """Cells of vision states over the whole sphere around a rig's pivot (``resolution`` square, radians).

    ``neighbours``/``neighbour_angle``/``neighbour_start``: for each cell, the cells within
    ``max_neighbour_angle`` (itself first) as one flat list in CSR form. ``T_se`` is exact wherever the neighbourhood
    rule admits no cell farther than that angle, i.e. for depths ``SR ≥ v_max t / max_neighbour_angle``
    (0.19 m at 30 Hz, 2 m/s, 20°).
    """

    rig: RigGeometry
    resolution: float = np.deg2rad(5.0)
    max_neighbour_angle: float = np.deg2rad(20.0)
    states: np.ndarray = field(init=False)
    directions: np.ndarray = field(init=False)
    neighbours: np.ndarray = field(init=False)
    neighbour_angle: np.ndarray = field(init=False)
    neighbour_start: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        res = check_positive("safe_region.resolution", self.resolution)
        check_positive("safe_region.max_neighbour_angle", self.max_neighbour_angle)
        n_pan, n_tilt = round(2 * np.pi / res), round(np.pi / res)
        if abs(n_pan * res - 2 * np.pi) > 1e-6 or n_pan < 4:
            raise ValueError(f"safe_region.resolution: {np.rad2deg(res):.4g}° must divide 360°")
        pan = -np.pi + res * (np.arange(n_pan) + 0.5)
        tilt = -np.pi / 2 + (np.pi / n_tilt) * (np.arange(n_tilt) + 0.5)
        tt, pp = np.meshgrid(tilt, pan, indexing="ij")
        states = np.stack([pp.ravel(), tt.ravel()], axis=-1)
        dirs = self.rig.direction(states)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "directions", dirs)
        nb, angle, start = _builder[0](dirs, self.max_neighbour_angle)
        object.__setattr__(self, "neighbours", nb)
        object.__setattr__(self, "neighbour_angle", angle)
        object.__setattr__(self, "neighbour_start", start)

    @property
    def size(self) -> int:
        return len(self.states)

    def cell_of(self, states: np.ndarray) -> np.ndarray:
        """Index of the cell containing each vision state ``(..., 2)`` (pan wrapped, tilt clipped)."""
        n_pan = round(2 * np.pi / self.resolution)
        n_tilt = self.size // n_pan
        s = np.asarray(states, dtype=float)
        ip = np.floor(((s[..., 0] + np.pi) % (2 * np.pi)) / self.resolution).astype(int) % n_pan
        it = np.clip(np.floor((s[..., 1] + np.pi / 2) / (np.pi / n_tilt)).astype(int), 0, n_tilt - 1)
        return it * n_pan + ip


@dataclass(frozen=True)
class SafeRegionUpdate:
    """The safe region after ``T_s``: ``depth`` per cell, ``reason`` (SEEN/RADIAL/LATERAL), ``source`` cell."""

    depth: np.ndarray
    reason: np.ndarray
    source: np.ndarray


def initial_safe_region(grid: SafeRegionGrid, d_max: float) -> np.ndarray:
    """Paper eq. (SR⁰): ``SR⁰(s_vk) = d_max`` for every discrete vision state."""
    return np.full(grid.size, check_positive("d_max", d_max))


def t_sc(depth: np.ndarray, v_max: float, t: float) -> np.ndarray:
    """Paper eq. (safe_region) ``T_sc``: radial shrink ``SR − v_max t`` (floored at 0)."""
    return np.maximum(depth - v_max * t, 0.0)


@numba.njit(cache=True)
def _t_se_kernel(depth, neighbours, angle, start, vt, value, source):  # pragma: no cover - compiled
    """Each list is sorted by angle, and no depth is below the smallest one: a cell's scan ends once no later
    neighbour can pass (``angle · d_min ≥ vt``) or none can be shallower than the best so far (``best ≤ d_min``)."""
    n = len(start)
    d_min = np.inf
    for k in range(n):
        d_min = min(d_min, depth[k])
    for k in range(n):
        end = start[k + 1] if k + 1 < n else len(neighbours)
        best, arg = depth[k], k  # a cell is always its own neighbour
        for i in range(start[k] + 1, end):
            if best <= d_min or angle[i] * d_min >= vt:
                break
            j = neighbours[i]
            d = depth[j]
            if angle[i] * d < vt and d < best:
                best, arg = d, j
        value[k], source[k] = best, arg


def t_se(depth: np.ndarray, grid: SafeRegionGrid, v_max: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Paper eq. (safe_region) ``T_se``: ``min SR(s_vj)`` over ``N(s_vk) = {j : |s_vk − s_vj| · SR(s_vj) < v_max t}``.

    ``|·|`` is the arc between cell directions; a cell is always its own neighbour, so ``T_se`` never deepens it.
    ``depth``: ``(N,)``. Returns the value and the source cell of the minimum (compiled loop over the CSR lists).
    """
    depth = np.ascontiguousarray(depth, dtype=float)
    value, source = np.empty(grid.size), np.empty(grid.size, np.int64)
    _t_se_kernel(depth, grid.neighbours, grid.neighbour_angle, grid.neighbour_start, v_max * t, value, source)
    return value, source


def t_s(depth: np.ndarray, grid: SafeRegionGrid, v_max: float, t: float, seen_depth: np.ndarray) -> SafeRegionUpdate:
    """Paper eq. (T_s): seen cells reset to the depth seen free, the others take ``min(T_sc, T_se)``.

    ``depth``, ``seen_depth``: ``(N,)``; ``seen_depth`` is NaN where a cell was not in view, ``d_max`` where it was
    seen clear (as in the paper), shorter where the view was blocked (e.g. by the arm).
    """
    check_positive("v_max", v_max)
    check_positive("t", t)
    radial = t_sc(depth, v_max, t)
    lateral, source = t_se(depth, grid, v_max, t)
    seen = np.isfinite(seen_depth)
    unseen_depth = np.minimum(radial, lateral)
    reason = np.where(seen, SEEN, np.where(lateral < radial, LATERAL, RADIAL))
    own = np.arange(grid.size)
    return SafeRegionUpdate(
        depth=np.where(seen, np.nan_to_num(seen_depth), unseen_depth),
        reason=reason,
        source=np.where(reason == LATERAL, source, own),
    )


def visible_free_depth(grid: SafeRegionGrid, state: np.ndarray, capsules: np.ndarray, d_max: float) -> np.ndarray:
    """Depth seen free along each cell's ray from vision state ``state`` (NaN outside the frustum).

    In the frustum the ray is free up to ``d_max`` or to the first arm capsule it hits (DESIGN.md §8.7).
    ``capsules``: ``(C, 7)`` at the capture configuration.
    """
    state = grid.rig.check_states(state)
    far = np.full(grid.size, d_max)
    in_view = grid.rig.in_frustum(state, grid.rig.position + grid.directions * min(1.0, d_max))
    hit = ray_capsule_distance(np.broadcast_to(grid.rig.position, grid.directions.shape), grid.directions, capsules)
    return np.where(in_view, np.minimum(far, hit), np.nan)


@dataclass(frozen=True)
class PotentialParams:
    """Potential-SCE parameters: approach speed, envelope radius, position σ, count cap, merging voxel (m)."""

    v_max: float = 2.0
    radius: float = 0.1
    sigma: float = 0.5
    max_count: int = 32
    voxel: float = 0.1

    def __post_init__(self) -> None:
        for name in ("v_max", "sigma", "voxel"):
            check_positive(f"potentials.{name}", getattr(self, name))
        if not 0.0 <= self.radius <= 5.0 or self.max_count < 0:
            raise ValueError(f"potentials.radius/max_count: need 0–5 m and ≥ 0, got {self.radius}, {self.max_count}")


def spawn_potentials(
    grid: SafeRegionGrid,
    update: SafeRegionUpdate,
    horizon_caps: np.ndarray,
    horizon: float,
    d_max: float,
    params: PotentialParams,
) -> tuple[SCEs, np.ndarray]:
    """Potential SCEs ``s_eh(SR, O)`` (paper §IV-C-2, DESIGN.md §8.8) and their source cells.

    One per shrunk cell whose boundary point ``pivot + SR · dir`` can reach the arm within the horizon: on the cell's
    ray at the safe-region depth, velocity ``v_max`` toward the nearest point of the arm over the horizon
    (``horizon_caps``: ``(n, C, 7)``), certainty 0, covariance ``σ² I``. Cells are ranked by clearance to the arm
    (at the horizon's start, middle and end); the nearest per ``voxel`` and at most ``max_count`` are kept.
    """
    # the shrunk cells, their boundary points and the first point per voxel (geometry.first_per_voxel), compiled
    depth, reason = np.ascontiguousarray(update.depth, dtype=float), np.ascontiguousarray(update.reason)
    cells, points, first = shrunk_voxel_points(grid.directions, depth, reason, d_max, grid.rig.position, params.voxel)
    # One potential per voxel, ranked by clearance to the arm at mid-horizon (nearest first).
    mid = np.ascontiguousarray(horizon_caps[len(horizon_caps) // 2], dtype=float)
    coarse = step_clearance(np.ascontiguousarray(points[first])[None], mid[None])[0]  # capsule_clearance, compiled
    reach = coarse - params.v_max * horizon < params.radius
    order = first[reach][np.argsort(coarse[reach], kind="stable")][: params.max_count]
    cells, points = cells[order], points[order]
    caps = np.ascontiguousarray(horizon_caps, dtype=float).reshape(-1, 7)
    nearest = nearest_on_capsules(points, caps)  # point_segment_distance, argmin of the surface distance
    k = len(cells)
    vel = params.v_max * unit(nearest - points)
    sig = np.tile([params.sigma, 1.0, params.v_max, 1.0], (k, 1))
    # built from finite points and the (validated) parameters: SPD by construction, not checked again
    sces = SCEs.trusted(
        x=as_finite("potential.x", points, (k, 3)),
        o=np.zeros((k, 3)),
        v=vel,
        w=np.zeros((k, 3)),
        cov=isotropic_cov(sig),
        u=np.zeros(k),
        radius=np.full(k, params.radius),
        potential=np.ones(k, bool),
    )
    return sces, cells

"""The numba-compiled kernels, compiled (or loaded from numba's on-disk cache) in one go.

A launcher calls :func:`warm_up` before it starts its services, so that on a fresh machine the kernels are compiled
once and cached instead of by every service process at the same time.
"""

from __future__ import annotations

import numpy as np

from .arm import load_jaka_zu7
from .camera import PinholeCamera
from .cell import default_rigs
from .coos import Coos, CoosParams, PlanningInput
from .depth_processing import back_project, part_measurements, visible_cells, voxel_downsample
from .detector_model import person_sizes
from .link_kernels import PointIndex, broad_phase
from .octree import OccupancyMap, OctreeParams
from .raycast import noisy_frame, render_depth
from .rig import RigGeometry
from .safe_region import SafeRegionGrid, initial_safe_region, t_s
from .sce import SCEs, isotropic_cov


def warm_up() -> None:
    """Run every compiled kernel once on small inputs."""
    warm_up_coos()
    cam = PinholeCamera()
    caps = np.array([[1.0, 0.0, -0.2, 1.0, 0.0, 0.2, 0.1]])
    depth, labels = render_depth(cam, np.eye(3), np.zeros(3), caps, [1], np.array([[2.0, -1, -1, 2.1, 1, 1]]), [9])
    for noise in (depth, np.zeros((0, 0), np.float32)):
        noisy_frame(depth, labels, noise, *cam.depth_noise_factors(), 0.1, np.zeros(5, np.int32), 5)
    depth, labels = (np.frombuffer(a.tobytes(), a.dtype).reshape(a.shape) for a in (depth, labels))  # as received
    part_measurements(cam, depth, labels, depth > 0, np.eye(3), np.zeros(3), 1, {1: 0.0})
    person_sizes(labels, depth > 0, 5, 1)
    voxel_downsample(back_project(cam, depth, np.eye(3), np.zeros(3), depth > 0), 0.02)
    grid = SafeRegionGrid(RigGeometry(position=np.zeros(3)), resolution=np.deg2rad(30.0))
    visible_cells(grid, cam, depth, depth > 0, np.eye(3), 3.0)
    t_s(initial_safe_region(grid, 3.0), grid, 2.0, 0.1, np.full(grid.size, np.nan))
    OccupancyMap(OctreeParams(lower=(0.0, 0.0, 0.0), upper=(0.2, 0.2, 0.2))).insert(
        np.zeros(3), np.full((1, 3), 0.1), 0.0
    )
    caps = load_jaka_zu7().capsules_at(np.zeros(6))
    index = PointIndex(np.zeros((1, 3)), 0.05)
    broad_phase(caps, np.zeros((1, 4)), index.points, index.reach, index.lo, index.block, index.dims, index.starts,
                np.zeros((1, 6)), 0.03)  # fmt: skip


def warm_up_coos() -> None:
    """Compile (or load from the cache) the kernels of both modules by planning one small cycle (30° grids, two
    SCEs, one at rest, and potential SCEs); for :func:`warm_up`, so that service processes do
    not all compile them at once."""
    rigs = default_rigs()
    grids = tuple(SafeRegionGrid(r, resolution=np.deg2rad(30.0)) for r in rigs)
    coos = Coos(rigs, grids, CoosParams())
    caps = np.tile([0.2, 0.0, 0.1, 0.5, 0.0, 0.4, 0.06], (coos.params.steps + 1, 2, 1))
    regions = tuple(t_s(initial_safe_region(g, 3.0), g, 2.0, 1.0, np.full(g.size, np.nan)) for g in grids)
    x, v, zero = (
        np.array([[0.8, 0.2, 0.4], [0.7, -0.2, 0.3]]),
        np.array([[-0.5, 0.0, 0.0], [0.0] * 3]),
        np.zeros((2, 3)),
    )
    cov = isotropic_cov(np.tile([0.05, 0.2, 0.2, 0.5], (2, 1)))
    sces = SCEs(x, zero, v, zero, cov, np.full(2, 0.5), np.full(2, 0.06), np.zeros(2, bool))
    coos.plan(PlanningInput(np.zeros((2, 2)), caps, np.ascontiguousarray(caps[:, 0, 3:6]), sces, regions))

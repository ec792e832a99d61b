"""The numba-compiled kernels, compiled (or loaded from numba's on-disk cache) in one go.

A launcher calls :func:`warm_up` before it starts its services, so that on a fresh machine the kernels are compiled
once and cached instead of by every service process at the same time.
"""

from __future__ import annotations

import numpy as np

from .arm import load_jaka_zu7
from .camera import PinholeCamera
from .depth_processing import part_measurements
from .link_kernels import PointIndex, broad_phase
from .octree import OccupancyMap, OctreeParams
from .raycast import render_depth
from .rig import RigGeometry
from .safe_region import SafeRegionGrid, initial_safe_region, t_s


def warm_up() -> None:
    """Run every compiled kernel once on small inputs."""
    cam = PinholeCamera()
    caps = np.array([[1.0, 0.0, -0.2, 1.0, 0.0, 0.2, 0.1]])
    depth, labels = render_depth(cam, np.eye(3), np.zeros(3), caps, [1], np.array([[2.0, -1, -1, 2.1, 1, 1]]), [9])
    part_measurements(cam, depth, labels, depth > 0, np.eye(3), np.zeros(3), 1, {1: 0.0})
    grid = SafeRegionGrid(RigGeometry(position=np.zeros(3)), resolution=np.deg2rad(30.0))
    t_s(initial_safe_region(grid, 3.0), grid, 2.0, 0.1, np.full(grid.size, np.nan))
    OccupancyMap(OctreeParams(lower=(0.0, 0.0, 0.0), upper=(0.2, 0.2, 0.2))).insert(
        np.zeros(3), np.full((1, 3), 0.1), 0.0
    )
    caps = load_jaka_zu7().capsules_at(np.zeros(6))
    index = PointIndex(np.zeros((1, 3)), 0.05)
    broad_phase(caps, np.zeros((1, 4)), index.points, index.reach, index.lo, index.block, index.dims, index.starts,
                np.zeros((1, 6)), 0.03)  # fmt: skip

"""The occupied cells of the occupancy map as the planner checks them: their centres, indexed for the compiled broad
phase, and FCL's octree of them, written (octomap binary) and read by FCL only when a link first comes near a cell.

Most maps are replaced by the next cloud's before any check gets past the broad phase, so building the octree on
demand saves the octomap export and FCL's parse of nearly every map; one map object is shared by the scenes of one
thread (the full and the cut margins), so what is built is built once.
"""

from __future__ import annotations

import functools

import fcl
import numpy as np

from .link_kernels import PointIndex
from .octomap_format import OCCUPIED, octomap_binary_data
from .octree import OccupancyMap


class CollisionMap:
    """Occupied cells: ``centres`` ``(N, 3)`` (m) and their octree Morton ``codes``, cells ``resolution`` m wide."""

    def __init__(self, resolution: float, centres: np.ndarray, codes: np.ndarray) -> None:
        if len(centres) != len(codes):
            raise ValueError(f"codes: {len(codes)} for {len(centres)} cell centres")
        self.resolution = float(resolution)
        self.centres = np.ascontiguousarray(centres, float).reshape(-1, 3)
        self.codes = np.asarray(codes, np.uint64)

    @classmethod
    def of(cls, occupancy: OccupancyMap) -> CollisionMap:
        """The occupied cells of an occupancy map as they are now."""
        return cls(occupancy.p.octomap_resolution, *occupancy.occupied_cells())

    @classmethod
    def empty(cls, resolution: float = 0.02) -> CollisionMap:
        return cls(resolution, np.zeros((0, 3)), np.zeros(0, np.uint64))

    def unbuilt(self) -> CollisionMap:
        """The same cells with their own octree, not yet built (for another thread)."""
        return CollisionMap(self.resolution, self.centres, self.codes)

    def binary(self) -> bytes:
        """octomap's ``writeBinaryData`` of the occupied cells (:func:`octomap_binary_data`)."""
        return octomap_binary_data(self.codes, np.full(len(self.codes), OCCUPIED))[0]

    @functools.cached_property
    def index(self) -> PointIndex:
        """The centres bucketed for the broad phase (each scene searches it to its own reach)."""
        return PointIndex(self.centres, 0.0)

    @functools.cached_property
    def octree(self) -> fcl.CollisionObject | None:
        """FCL's octree of the cells (None for no cells), built on first use."""
        if not len(self.codes):
            return None
        return fcl.CollisionObject(fcl.OcTree(self.resolution, data=np.frombuffer(self.binary(), np.int8)))

"""Each rig's safe region as the tracker keeps it (paper §IV-C-2): the cells seen free since the last update take the
deepest depth seen, the others shrink by ``T_sc`` / ``T_se`` (:func:`cease_model.safe_region.t_s`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cease_model.safe_region import SafeRegionGrid, SafeRegionUpdate, initial_safe_region, t_s


class SafeRegions:
    def __init__(self, grids: dict[str, SafeRegionGrid], rigs: tuple[str, ...], d_max: float, v_max: float) -> None:
        self.grids, self.d_max, self.v_max = grids, d_max, v_max
        self.depth = {rig: initial_safe_region(grids[rig], d_max) for rig in rigs}
        self.update: dict[str, SafeRegionUpdate] = {
            rig: t_s(self.depth[rig], grids[rig], v_max, 1e-3, np.full(grids[rig].size, d_max)) for rig in rigs
        }
        self.seen = {rig: np.full(grids[rig].size, np.nan) for rig in rigs}
        self.stamp = 0.0

    def seen_free(self, rig: str, cells: np.ndarray, free: np.ndarray) -> None:
        """A frame's visibility: ``free`` depth along each of ``cells`` (the deepest view since the update counts)."""
        size = self.grids[rig].size
        if len(cells) != len(free) or (len(cells) and (cells.min() < 0 or cells.max() >= size)):
            raise ValueError(f"cells: {len(cells)} cells / {len(free)} depths, indices must be in [0, {size})")
        self.seen[rig][cells] = np.fmax(self.seen[rig][cells], np.clip(free, 0.0, self.d_max))

    def evolve(self, now: float) -> None:
        """``T_s`` for every rig over the time since the last update, with the cells seen meanwhile."""
        dt, self.stamp = max(now - self.stamp, 1e-6), now
        for rig in self.depth:
            self.update[rig] = t_s(self.depth[rig], self.grids[rig], self.v_max, dt, self.seen[rig])
            self.depth[rig] = self.update[rig].depth
            self.seen[rig].fill(np.nan)

    def messages(self) -> dict[str, dict[str, Any]]:
        """The ``cease/safe_region/v1`` body of every rig."""
        return {
            rig: {
                "rig": rig,
                "depth": up.depth,
                "reason": up.reason.astype(np.uint8),
                "source": up.source.astype(np.int32),
            }
            for rig, up in self.update.items()
        }

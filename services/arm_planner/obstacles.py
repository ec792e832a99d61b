"""The planner's obstacle model: the octree of what the cameras saw, the SCE envelopes and the known boxes, kept in
two collision scenes (full margins, and cut margins for starts or goals too close to plan with them) and mirrored
into the planning thread's own pair (no scene is shared between threads)."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from cease_model.arm import ArmModel
from cease_model.collision_map import CollisionMap
from cease_model.octree import OccupancyMap, OctreeParams
from cease_model.planning import CollisionScene, PlannerParams, drop_known_points


class Obstacles:
    def __init__(
        self,
        arm: ArmModel,
        planner: PlannerParams,
        octree: OctreeParams,
        boxes: np.ndarray,
        paddings: tuple[float, float],
    ) -> None:
        self.arm, self.planner, self.octree, self.boxes = arm, planner, octree, boxes
        self.box_padding, self.self_padding = paddings
        self.map = OccupancyMap(octree)
        self.scene, self.tight_scene = self._pair()
        self.worker_scenes = self._pair()
        self.cells: CollisionMap | None = None
        self.last_sces: dict[str, Any] | None = None
        self.dirty = False
        self.skipped = 0  # clouds that came before the first joint state

    def _pair(self) -> tuple[CollisionScene, CollisionScene]:
        """The obstacles with the full margins, and with them cut (half padding, SCE envelopes at the part's own
        size) for leaving a start or reaching a goal too close to plan with the full margins."""
        p = self.planner
        relaxed = replace(p, padding=0.5 * p.padding, sce_padding=0.0, sce_max_growth=0.0)
        pair = (CollisionScene(self.arm, p), CollisionScene(self.arm, relaxed))
        for scene in pair:
            scene.set_boxes(self.boxes)
        return pair

    @property
    def scenes(self) -> tuple[CollisionScene, CollisionScene]:
        return self.scene, self.tight_scene

    def set_sces(self, body: dict[str, Any]) -> None:
        self.last_sces = body
        for scene in self.scenes:
            scene.set_sces(body["x"], body["radius"], body["cov"], body["u"])

    def insert_cloud(self, body: dict[str, Any], q: np.ndarray | None, now: float) -> None:
        """Integrate a rig's cloud: points on known boxes and on the arm itself are dropped first. Before the first
        joint state the arm cannot be told from an obstacle: the cloud is skipped (a restarted planner would map the
        arm into its own way)."""
        if q is None:
            self.skipped += 1
            return
        caps = self.arm.capsule_segments(q)[0]
        points = drop_known_points(body["points"], self.boxes, self.box_padding, caps, self.self_padding)
        self.map.insert(body["camera_position"], points, now)
        self.dirty = True

    def refresh(self) -> None:
        """The scenes get the map as it is now (if clouds came since)."""
        if self.dirty:
            self.cells = CollisionMap.of(self.map)
            for scene in self.scenes:
                scene.set_map(self.cells)
            self.dirty = False

    def update_workers(self) -> tuple[CollisionScene, CollisionScene]:
        """The planning thread's scenes with the main thread's map (its own copy: FCL's octree is built per thread)
        and SCEs."""
        cells = None if self.cells is None else self.cells.unbuilt()
        for scene in self.worker_scenes:
            if cells is not None:
                scene.set_map(cells)
            if self.last_sces is not None:
                b = self.last_sces
                scene.set_sces(b["x"], b["radius"], b["cov"], b["u"])
        return self.worker_scenes

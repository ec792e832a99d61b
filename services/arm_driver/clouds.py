"""The rigs' latest obstacle clouds as speed and separation monitoring sees them: points on the known boxes and on
the arm dropped (as the planner drops them from its octree), then isolated points (noise: a box edge beyond its
padding, a flying pixel); only those within reach of the arm kept; a rig's cloud forgotten once received more than
``max_age`` ago. Which part each point belongs to, if any, is decided against the SCEs
(:func:`cease_model.ssm.point_owners`)."""

from __future__ import annotations

import numpy as np

from cease_model.arm import ArmModel
from cease_model.depth_processing import isolated_points
from cease_model.planning import drop_known_points
from cease_model.scene_kernels import point_clearance

# m: cloud points farther than this from every link cannot limit the speed (eq. 1's S_p at the arm's top joint speed
# and acceleration, an object at 2 m/s: about 1.35 m)
REACH = 1.5
# a kept point has at least this many others within this radius (m; the clouds are downsampled to 2 cm voxels, a
# 10 cm hand seen from one side leaves some 15)
NEIGHBOURS, NEIGHBOUR_RADIUS = 3, 0.05


class CloudPoints:
    def __init__(self, arm: ArmModel, boxes: np.ndarray, paddings: tuple[float, float], max_age: float = 0.5) -> None:
        """``paddings``: how near a known box and the arm a point is taken to be theirs (the planner's)."""
        self.arm, self.boxes, self.max_age = arm, np.asarray(boxes, float).reshape(-1, 6), max_age
        self.box_padding, self.self_padding = paddings
        self.latest: dict[str, tuple[float, float, np.ndarray]] = {}  # rig → (received at, captured at, points)
        self.inserted = 0  # clouds kept so far (with :meth:`fresh`, what the kept points depend on)

    def insert(self, rig: str, points: np.ndarray, captured: float, q: np.ndarray, now: float) -> None:
        """A rig's cloud ``captured`` at (taken within ``max_age`` before ``now``: a camera clock off the host's),
        received at ``now`` with the arm at ``q``: what is not a box or the arm, within reach. Clouds received more
        than ``max_age`` ago are forgotten (whatever their rig's name)."""
        caps = self.arm.capsules_at(q)
        kept = drop_known_points(points, self.boxes, self.box_padding, caps, self.self_padding)
        if len(kept):  # within reach, and their neighbours: the outlier filter counts as on the whole cloud
            clearance = point_clearance(kept, caps)
            near = clearance < REACH + NEIGHBOUR_RADIUS
            kept, clearance = kept[near], clearance[near]
            kept = kept[~isolated_points(kept, NEIGHBOUR_RADIUS, NEIGHBOURS) & (clearance < REACH)]
        self.latest = {r: c for r, c in self.latest.items() if now - c[0] <= self.max_age}
        self.latest[rig] = (now, float(np.clip(captured, now - self.max_age, now)), kept)
        self.inserted += 1

    def fresh(self, now: float) -> tuple[str, ...]:
        """The rigs whose latest cloud is at most ``max_age`` old."""
        return tuple(rig for rig, (t, _, _) in self.latest.items() if now - t <= self.max_age)

    def points(self, rigs: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
        """The kept points ``(N, 3)`` of ``rigs`` (:meth:`fresh`) and each one's capture time ``(N,)``."""
        if not rigs:
            return np.zeros((0, 3)), np.zeros(0)
        kept = [self.latest[rig] for rig in rigs]
        return np.concatenate([p for *_, p in kept]), np.concatenate([np.full(len(p), c) for _, c, p in kept])

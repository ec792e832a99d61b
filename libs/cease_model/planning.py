"""Arm motion checking and replanning: link capsules against the octree (FCL), the SCEs' envelopes and known
boxes; Bi-RRT (OMPL RRTConnect) in joint space with path simplification.

The base link is fixed and Link 1 turns in place on the base, so checks start at ``first_joint`` (2); the known
boxes (the table) are excluded from the octree and checked as boxes.
"""

from __future__ import annotations

import functools
from collections import deque
from dataclasses import dataclass

import fcl
import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from .arm import ArmModel
from .collision_map import CollisionMap
from .link_kernels import capsule_frame, configurations_broad_phase
from .scene_kernels import point_clearance
from .trajectory import JointLimits, SampledTrajectory, time_parameterize

ou.setLogLevel(ou.LOG_WARN)
ou.RNG.setSeed(1)  # OMPL takes one seed per process, before its first sample


@dataclass(frozen=True)
class PlannerParams:
    """Margins (m), SCE envelope inflation, planning budget and the joint-space resolution of checks (rad)."""

    padding: float = 0.03  # links against the octree and boxes
    sce_padding: float = 0.15  # links against SCE envelopes (chosen on training campaigns, README "Parameters")
    sce_sigmas: float = 2.0  # an SCE's envelope grows by this many position standard deviations ...
    sce_max_growth: float = 0.15  # ... up to this much
    sce_min_certainty: float = 0.05  # SCEs less certain than this are left to the octree and the CPE
    first_joint: int = 2
    plan_time: float = 0.12  # s for RRTConnect (a planning check must stay within the watchdog's heartbeat age)
    simplify_time: float = 0.03  # s for the path simplifier
    # > 0: the budgets in OMPL termination checks instead of seconds (what the times allowed before issue 16), so a
    # run does not depend on the machine's speed — what the in-line planner of a lockstep run uses
    plan_checks: int = 0
    simplify_checks: int = 0
    rrt_range: float = 0.6  # rad
    resolution: float = 0.04  # rad between checked configurations along a motion
    joint_range: float = 3.14  # planning bounds: the joint limits, and at most this far from the start (rad)


class CollisionScene:
    """What the arm must not touch: the octree of what was seen, SCE envelopes (spheres) and known boxes.

    FCL decides every contact with the octree and the boxes; a compiled broad phase first drops the capsules that
    are provably clear (no occupied cell centre within radius + padding + half a cell diagonal, no box overlap),
    for a whole sequence of configurations per call (FCL then takes the flagged ones in order).
    """

    def __init__(self, arm: ArmModel, params: PlannerParams = PlannerParams()) -> None:
        self.arm, self.p = arm, params
        self.links = np.array([i for i, c in enumerate(arm.capsules) if c.joint >= params.first_joint])
        self._objects = [
            fcl.CollisionObject(fcl.Capsule(arm.capsules[i].radius + params.padding, self._length(i)))
            for i in self.links
        ]
        self._box_objects: list[fcl.CollisionObject] = []
        self._boxes = np.zeros((0, 6))
        self.spheres = np.zeros((0, 4))
        self.checks = 0
        self._request = fcl.CollisionRequest()
        self.set_map(CollisionMap.empty())

    @property
    def occupied_cells(self) -> int:
        return len(self._occupied.points)

    def _length(self, i: int) -> float:
        c = self.arm.capsules[i]
        return float(np.linalg.norm(c.b - c.a))

    def set_map(self, cells: CollisionMap) -> None:
        """The map's occupied cells (:meth:`CollisionMap.of` an occupancy map): their centres go to the broad phase,
        their FCL octree is built when a flagged capsule first needs it (shared with every scene given the map)."""
        self._map = cells
        self._occupied = cells.index.reaching(self.p.padding + cells.resolution * np.sqrt(3) / 2 + 1e-6)

    def set_boxes(self, boxes: np.ndarray) -> None:
        """Axis-aligned boxes ``(N, 6)`` rows ``(min_xyz, max_xyz)``."""
        self._boxes = np.ascontiguousarray(boxes, float).reshape(-1, 6)
        self._box_objects = [
            fcl.CollisionObject(fcl.Box(*(b[3:] - b[:3])), fcl.Transform(0.5 * (b[:3] + b[3:]))) for b in self._boxes
        ]

    def set_sces(self, x: np.ndarray, radius: np.ndarray, cov: np.ndarray, u: np.ndarray) -> None:
        """SCE envelopes as spheres: part radius + padding + ``k σ_max`` (capped), for SCEs certain enough."""
        p = self.p
        n = len(u)
        for name, value, shape in (("x", x, (n, 3)), ("radius", radius, (n,)), ("cov", cov, (n, 4, 3, 3))):
            if np.shape(value) != shape:
                raise ValueError(f"{name}: shape {np.shape(value)} for {n} SCEs, expected {shape}")
        keep = np.asarray(u) >= p.sce_min_certainty
        if not keep.any():
            self.spheres = np.zeros((0, 4))
            return
        sigma = np.sqrt(np.linalg.eigvalsh(np.asarray(cov)[keep, 0])[:, -1])
        grown = np.asarray(radius)[keep] + p.sce_padding + np.minimum(p.sce_sigmas * sigma, p.sce_max_growth)
        self.spheres = np.ascontiguousarray(np.column_stack([np.asarray(x)[keep], grown]))

    def _fcl_hit(self, k: int, cap: np.ndarray, others: list[fcl.CollisionObject]) -> bool:
        obj = self._objects[k]
        obj.setTransform(fcl.Transform(*capsule_frame(cap)))
        return any(fcl.collide(obj, other, self._request, fcl.CollisionResult()) for other in others)

    def _broad(self, q: np.ndarray, stop: bool) -> tuple[np.ndarray, np.ndarray]:
        """Capsules and broad-phase flags of configurations ``q`` in one compiled call (with ``stop``: up to the
        first flagged one)."""
        a, m = self.arm, self._occupied
        caps, flags = configurations_broad_phase(
            q, self.links, *a.chain, self.spheres, m.points, m.reach, m.lo, m.block, m.dims, m.starts, self._boxes,
            self.p.padding, stop,
        )  # fmt: skip
        self.checks += len(flags)
        return caps, flags

    def _hit(self, caps: np.ndarray, flags: np.ndarray) -> bool:
        """Whether one configuration's flagged capsules ``(L, 7)`` touch: a sphere, or what FCL finds."""
        if flags[0] < 0:
            return True
        return any(
            flag
            and self._fcl_hit(
                k, caps[k], ([self._map.octree] if flag & 1 else []) + (self._box_objects if flag & 2 else [])
            )
            for k, flag in enumerate(flags.tolist())
        )

    def collides_one(self, q: np.ndarray) -> bool:
        """Whether a checked link of configuration ``q`` touches an SCE envelope, the map or a box."""
        return self.first_collision(np.asarray(q)[None]) == 0

    def collides(self, q: np.ndarray) -> np.ndarray:
        """Per configuration of ``q`` ``(N, nq)``: :meth:`collides_one`."""
        caps, flags = self._broad(np.ascontiguousarray(np.atleast_2d(q), float), False)
        return np.array([bool(f.any()) and self._hit(c, f) for c, f in zip(caps, flags, strict=True)], bool)

    def first_collision(self, q: np.ndarray) -> int:
        """Index of the first colliding configuration of a sequence, or −1 (stops at the first hit)."""
        q = np.ascontiguousarray(np.atleast_2d(q), float)
        done = 0
        while done < len(q):
            caps, flags = self._broad(q[done:], True)
            done += len(flags)
            if flags[-1].any() and self._hit(caps[-1], flags[-1]):
                return done - 1
        return -1


@functools.cache
def _motion_order(segments: int) -> np.ndarray:
    """Where OMPL's discrete motion check looks between a motion's ends, in its order: the middle state, then the
    middles of the halves, and so on (fractions of the motion)."""
    order, queue = [], deque([(1, segments - 1)] if segments >= 2 else [])
    while queue:
        lo, hi = queue.popleft()
        mid = (lo + hi) // 2
        order.append(mid)
        queue.extend(([(lo, mid - 1)] if lo < mid else []) + ([(mid + 1, hi)] if hi > mid else []))
    return np.array(order, float) / segments


class _MotionValidator(ob.MotionValidator):
    """OMPL's discrete motion check (the end state, then the states between at the space's longest valid segment
    in bisection order), with the states checked in batches instead of one Python call each: the same answers
    from the same states at a fraction of the cost."""

    def __init__(self, info: ob.SpaceInformation, scene: CollisionScene) -> None:
        super().__init__(info)
        self.space, self.scene, self.n = info.getStateSpace(), scene, scene.arm.nq

    def checkMotion(self, s1: ob.State, s2: ob.State) -> bool:  # noqa: N802 - OMPL's name
        a = np.array([s1[j] for j in range(self.n)])
        b = np.array([s2[j] for j in range(self.n)])
        between = a + (b - a) * _motion_order(self.space.validSegmentCount(s1, s2))[:, None]
        return self.scene.first_collision(np.vstack([b[None], between])) < 0


def reseed(seed: int) -> None:
    """Restart OMPL's one random sequence at ``seed`` (OMPL does, though it logs that it may not): a run that plans
    in line and with :attr:`PlannerParams.plan_checks` budgets then repeats exactly, whatever ran before it."""
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(max(int(seed), 1))
    ou.setLogLevel(ou.LOG_WARN)


def _budget(seconds: float, checks: int) -> ob.PlannerTerminationCondition:
    """Stop after ``seconds``, or — deterministic — after ``checks`` termination checks when that is > 0."""
    if checks <= 0:
        return ob.timedPlannerTerminationCondition(seconds)
    count = iter(range(checks))
    return ob.PlannerTerminationCondition(lambda: next(count, None) is None)


def plan_path(scene: CollisionScene, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
    """A collision-free joint path ``(M, nq)`` from ``start`` to ``goal`` by RRTConnect, simplified; ``None`` if
    the start or goal is in collision or no exact solution is found within ``plan_time``."""
    p, arm = scene.p, scene.arm
    start, goal = np.asarray(start, float), np.asarray(goal, float)
    if scene.collides(np.stack([start, goal])).any():
        return None
    n = arm.nq
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    lo = np.maximum(arm.lower, np.minimum(start, goal) - p.joint_range)
    hi = np.minimum(arm.upper, np.maximum(start, goal) + p.joint_range)
    for j in range(n):
        bounds.setLow(j, float(lo[j]))
        bounds.setHigh(j, float(hi[j]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    def valid(state: ob.State) -> bool:
        return not scene.collides_one(np.array([state[j] for j in range(n)]))

    setup.setStateValidityChecker(valid)
    info = setup.getSpaceInformation()
    info.setStateValidityCheckingResolution(p.resolution / space.getMaximumExtent())
    motions = _MotionValidator(info, scene)  # held here too while OMPL uses it
    info.setMotionValidator(motions)
    planner = og.RRTConnect(info)
    planner.setRange(p.rrt_range)
    setup.setPlanner(planner)
    s, g = space.allocState(), space.allocState()
    for j in range(n):
        s[j], g[j] = float(start[j]), float(goal[j])
    setup.setStartAndGoalStates(s, g)
    if not setup.solve(_budget(p.plan_time, p.plan_checks)) or not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution(_budget(p.simplify_time, p.simplify_checks))
    path = setup.getSolutionPath()
    return np.array([[path.getState(k)[j] for j in range(n)] for k in range(path.getStateCount())])


def path_motion(
    scene: CollisionScene, start: np.ndarray, goal: np.ndarray, limits: JointLimits, t0: float, dt: float = 0.01
) -> SampledTrajectory | None:
    """A planned path from ``start`` (at rest) to ``goal``, time-parameterised from ``t0`` and checked again at
    every fifth sample (the smoothed motion may cut a corner of the path); ``None`` if either fails."""
    path = plan_path(scene, start, goal)
    motion = None if path is None else timed_path(path, limits, t0, dt)
    return None if motion is None or scene.first_collision(motion.q[::5]) >= 0 else motion


def timed_path(path: np.ndarray, limits: JointLimits, t0: float, dt: float = 0.01) -> SampledTrajectory | None:
    """:func:`~cease_model.trajectory.time_parameterize`, or ``None`` where TOPP-RA finds no parameterisation: a
    path the arm cannot be timed along is no path (the planner brakes and tries again)."""
    try:
        return time_parameterize(path, limits, t0, dt)
    except ValueError:
        return None


def drop_known_points(
    points: np.ndarray, boxes: np.ndarray, box_padding: float, arm_caps: np.ndarray, self_padding: float
) -> np.ndarray:
    """Cloud points that are neither on a known box (grown by ``box_padding``) nor within ``self_padding`` of the
    arm's capsules (``(C, 7)``): what is left for the octree."""
    points = np.asarray(points, float).reshape(-1, 3)
    if len(boxes) and len(points):
        inside = np.all(points[:, None] >= boxes[None, :, :3] - box_padding, axis=-1)
        inside &= np.all(points[:, None] <= boxes[None, :, 3:] + box_padding, axis=-1)
        points = points[~inside.any(axis=1)]
    if len(arm_caps) and len(points):
        points = points[point_clearance(points, arm_caps) > self_padding]
    return points


def retreat_path(scene: CollisionScene, driven: np.ndarray, stride: int = 5) -> np.ndarray | None:
    """Back along the path driven (``driven``: configurations, oldest first, the last one where the arm is now) to
    the nearest configuration that is clear with all margins: the way out when the arm stopped too close to an
    obstacle to plan from where it is. ``None`` if nothing driven is clear."""
    back = np.asarray(driven, float)[::-1]
    for k in range(stride, len(back), stride):
        if not scene.collides_one(back[k]):
            return back[: k + 1 : stride]
    return None

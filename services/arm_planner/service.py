"""Arm planner: an octree of what the cameras saw, the arm's trajectory checked against it and the SCEs, and Bi-RRT
replanning around what blocks it.

The task is the scenario's waypoint schedule: segment ``k`` goes from waypoint ``k`` to ``k + 1`` in the scenario's
time (a minimum-jerk straight line, the *original*). At ``check_hz`` the rest of the current trajectory (up to
``lookahead``) is checked against the map, the SCE envelopes and the table; it is also blocked when the tracker's
CPE of the arm's plan exceeds ``cpe_threshold``. A blocked trajectory is replaced by: brake along it, then an
RRTConnect path from the stop to the segment's goal, time-parameterised within the joint limits (*replan*). No
path: the brake alone (*stop*), retried every check until a path exists. Trajectories start where the arm is, so
the driver never jumps.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from cease_model.arm import ArmModel
from cease_model.octree import OctreeParams
from cease_model.planning import PlannerParams, path_motion, reseed, retreat_path, timed_path
from cease_model.trajectory import (
    JointLimits,
    SampledTrajectory,
    brake_along,
    hold,
    load_toppra,
    min_jerk_segment,
)
from cease_runtime.bus import Message, Node, QoS

from .obstacles import Obstacles

log = logging.getLogger("cease.arm_planner")

# the in-line planner's budgets in termination checks (≈ 1 ms each when chosen; kept when issue 16 made the
# checks faster, so that lockstep runs plan as they did)
INLINE_CHECKS = (120, 40)


@dataclass(frozen=True)
class ArmPlannerParams:
    waypoints: np.ndarray
    times: np.ndarray
    loop: bool
    limits: JointLimits
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    octree: OctreeParams = field(default_factory=OctreeParams)
    planner: PlannerParams = field(default_factory=PlannerParams)
    check_hz: float = 10.0
    lookahead: float = 2.0  # s of the trajectory checked each time
    check_dt: float = 0.05  # s between checked configurations
    cpe_threshold: float = 0.5
    cpe_holdoff: float = 1.0  # s after a replan before the CPE alone may trigger another
    goal_tolerance: float = 0.02  # rad
    box_padding: float = 0.03  # cloud points this close to a known box are the box
    self_padding: float = 0.05  # cloud points this close to the arm are the arm
    retry_s: float = 0.5  # s between planning attempts while stopped for want of a path
    dt: float = 0.01
    planning_thread: bool = False  # plan off the service thread (real time); the lockstep run plans in line


class ArmPlanner:
    def __init__(self, node: Node, params: ArmPlannerParams, arm: ArmModel) -> None:
        self.node, self.p, self.arm = node, params, arm
        paddings = (params.box_padding, params.self_padding)
        planner = params.planner
        if not params.planning_thread and not planner.plan_checks:  # in line (lockstep): a run repeats exactly
            planner = replace(planner, plan_checks=INLINE_CHECKS[0], simplify_checks=INLINE_CHECKS[1])
            reseed(1)
        load_toppra()  # here, not in the first replan
        self.obstacles = Obstacles(arm, planner, params.octree, params.boxes, paddings)
        self.scene, self.tight_scene = self.obstacles.scenes
        self.checked_in = self.scene
        self.executor = ThreadPoolExecutor(1, "planning") if params.planning_thread else None
        self.pending: tuple | None = None
        self.q: np.ndarray | None = None
        self.qd = np.zeros(arm.nq)
        self.path_time: float | None = None  # where on its trajectory the driver is (behind the clock under SSM)
        self.driven: deque[np.ndarray] = deque(maxlen=300)  # the last 3 s of joint states at 100 Hz
        self.driver: dict | None = None
        self.cpe = 0.0
        self.segment = 0
        self.trajectory: SampledTrajectory | None = None
        self.kind = ""
        self.published_at = -np.inf
        self.body: dict | None = None
        self.next_id = 1
        self.last_blocked = ""
        self.last_cpe_replan = -np.inf
        self.retry_at = -np.inf
        self.done = False
        kinds = ("replans", "no_path", "segments", "blocked_map", "blocked_cpe", "retreats", "tight_plans")
        self.counts = dict.fromkeys(kinds, 0)
        self.plan_ms: list[float] = []
        node.subscribe("perception", "*", "obstacle_cloud", "cease/obstacle_cloud/v1", self.on_cloud)
        node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND)
        node.subscribe("arm_driver", "main", "arm_status", "cease/arm_status/v1", self.on_status, QoS.COMMAND)
        node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        node.timer(1.0 / params.check_hz, self.check)

    @property
    def scenes(self):
        return self.obstacles.scenes

    # inputs -------------------------------------------------------------------------------------------------
    def on_joint_state(self, msg: Message) -> None:
        self.q = self.arm.check_configurations(msg.body["q"])[0]
        self.qd = msg.body["qd"]
        self.driven.append(self.q)
        if "path_time_ns" in msg.body:
            self.path_time = msg.body["path_time_ns"] * 1e-9

    def on_status(self, msg: Message) -> None:
        self.driver = msg.body

    def on_sces(self, msg: Message) -> None:
        self.obstacles.set_sces(msg.body)
        self.cpe = float(msg.body["cpe_total"])

    def on_cloud(self, msg: Message) -> None:
        self.obstacles.insert_cloud(msg.body, self.q, self.node.now())

    # planning -----------------------------------------------------------------------------------------------
    def _goal(self, segment: int) -> tuple[np.ndarray, float]:
        w, t = self.p.waypoints, self.p.times
        k = segment % (len(w) - 1)
        return w[k + 1], float(t[k + 1] - t[k])

    def _publish(self, traj: SampledTrajectory, kind: str) -> None:
        self.trajectory, self.kind, self.published_at = traj, kind, self.now()
        # newer than what the driver follows and at least the cell's ms: a restarted planner's ids are newer too
        following = self.driver["trajectory_id"] if self.driver is not None else 0
        self.next_id = max(self.next_id, following + 1, self.node.now_ns() // 1_000_000)
        self.body = {
            "id": self.next_id,
            "kind": kind,
            "segment": self.segment,
            "t0_ns": round(traj.t0 * 1e9),
            "dt": traj.dt,
            "q": traj.q,
        }
        self.next_id += 1
        self.node.publish("trajectory", "cease/arm_trajectory/v1", self.body, QoS.COMMAND)
        if kind == "original":
            self.node.publish("original", "cease/arm_trajectory/v1", self.body, QoS.COMMAND)

    def start_segment(self, now: float) -> None:
        goal, duration = self._goal(self.segment)
        self.counts["segments"] += 1
        self.checked_in = self.scene
        self._publish(min_jerk_segment(self.q, goal, duration, self.p.limits, now, self.p.dt), "original")

    def blocked(self, now: float) -> str:
        """Why the rest of the current trajectory may not be followed ('' if it may)."""
        traj = self.trajectory
        t = np.arange(now, min(now + self.p.lookahead, traj.end) + self.p.check_dt, self.p.check_dt)
        if self.checked_in.first_collision(traj(t)) >= 0:
            self.counts["blocked_map"] += 1
            return "collision"
        wall = self.node.now()
        if self.cpe > self.p.cpe_threshold and wall - self.last_cpe_replan >= self.p.cpe_holdoff and now < traj.end:
            self.counts["blocked_cpe"] += 1
            self.last_cpe_replan = wall
            return "cpe"
        return ""

    def replan(self, now: float, why: str) -> None:
        """Brake along the current trajectory (or stay, if the driver holds the arm), then a new path from the stop to
        the segment's goal; only the brake when no path exists. With a planning thread the brake goes out at once
        and the path follows when found (the check keeps beating meanwhile)."""
        goal, _ = self._goal(self.segment)
        if self.driver_holding(now):
            brake = hold(self.q, now, self.p.dt)
        else:
            brake = brake_along(self.trajectory, now, self.p.limits)
        if brake.end <= now + 1e-9 and self.scene.collides_one(brake.goal):
            back = retreat_path(self.scene, np.array([*self.driven, brake.goal]))
            timed = None if back is None else timed_path(back, self.p.limits, brake.end, self.p.dt)
            if timed is not None:  # stopped too close to plan: back out along the way it came first
                brake = brake.then(timed)
                self.counts["retreats"] += 1
        ends = np.stack([brake.goal, goal])
        tight = bool(self.scene.collides(ends).any() and not self.tight_scene.collides(ends).any())
        self.counts["tight_plans"] += tight  # the arm or its goal is too close: plan with the margins cut
        self.checked_in = self.tight_scene if tight else self.scene  # checked with the margins it was planned with
        job = (brake, goal, tight, why, time.perf_counter())
        if self.executor is None:
            self.finish_replan(job, self._solve(self.scenes, brake, goal, tight))
            return
        self._publish(brake, "brake")
        workers = self.obstacles.update_workers()
        self.pending = (self.executor.submit(self._solve, workers, brake, goal, tight), job)

    def _solve(self, scenes, brake: SampledTrajectory, goal: np.ndarray, tight: bool) -> SampledTrajectory | None:
        return path_motion(scenes[tight], brake.goal, goal, self.p.limits, brake.end, self.p.dt)

    def finish_replan(self, job: tuple, tail: SampledTrajectory | None) -> None:
        brake, _, _, why, t0 = job
        self.plan_ms.append((time.perf_counter() - t0) * 1e3)
        outcome = "no path" if tail is None else "ok"
        log.info("replan at %.2f s (%s): %s in %.0f ms", brake.t0, why, outcome, self.plan_ms[-1])
        if tail is None:
            self.counts["no_path"] += 1
            if self.kind != "stop":
                self._publish(brake, "stop")
            return
        late = self.now() - brake.end  # the path came after the brake ended: wait there until now, then go
        if late > 0:
            wait = SampledTrajectory(
                brake.end, brake.dt, np.repeat(brake.goal[None], int(np.ceil(late / brake.dt)) + 1, 0)
            )
            brake, tail = brake.then(wait), SampledTrajectory(wait.end, tail.dt, tail.q)
        self.counts["replans"] += 1
        self._publish(brake.then(tail), "replan")

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)

    def driver_holding(self, now: float) -> bool:
        """The arm rests and the driver does not follow our trajectory: it refused it (its status names the id and
        why), follows another one, or braked off it — a protective stop's brake, ended or frozen part way by SSM's
        zero speed scale. Then plan again from where the arm is, at rest, even where it stopped on our trajectory:
        a brake along ours would start at ours' speed there (evaluation scene 14549), and nothing else moves it."""
        d = self.driver
        if d is None or self.body is None or np.abs(self.qd).max() > 1e-3:
            return False  # no status yet, or still moving: wait for rest
        mine = self.body["id"]
        refused = d.get("refused_id") == mine
        if not refused and d["trajectory_id"] != mine and now - self.published_at <= 0.3:
            return False  # its answer to our newest trajectory may still be on the way
        return refused or d["trajectory_id"] != mine or d["mode"] != "follow"

    def check(self) -> None:
        """The periodic check, after the planner's status (a heartbeat the arm driver's watchdog listens to: sent
        first, its period stays the check's even when one check plans for a while)."""
        self.publish_status()
        self._check()

    def publish_status(self) -> None:
        body = {
            "trajectory_id": self.body["id"] if self.body is not None else 0,
            "kind": self.kind,
            "segment": self.segment,
            "blocked": self.last_blocked,
            "occupied_cells": self.scene.occupied_cells,
            "replans": self.counts["replans"],
            "no_path": self.counts["no_path"],
        }
        self.node.publish("status", "cease/planner_status/v1", body)

    def now(self) -> float:
        """Trajectory time: the driver's path time (the clock unless speed scaling holds it back)."""
        return self.node.now() if self.path_time is None else self.path_time

    def _check(self) -> None:
        if self.pending is not None:
            future, job = self.pending
            if not future.done():
                return  # the planning thread is at work; the arm brakes meanwhile
            self.pending = None
            self.finish_replan(job, future.result())
            return
        if self.q is None or self.done:
            return
        now = self.now()
        if self.trajectory is None:
            self.start_segment(now)
            return
        self.obstacles.refresh()
        goal, _ = self._goal(self.segment)
        arrived = now >= self.trajectory.end and np.max(np.abs(self.q - goal)) <= self.p.goal_tolerance
        if arrived and self.kind != "stop":
            self.segment += 1
            if not self.p.loop and self.segment >= len(self.p.waypoints) - 1:
                self.done = True
                return
            self.start_segment(now)
            return
        if self.driver is not None and self.driver["stopped_by"]:
            return  # a protective stop holds the arm; plan again once it is released
        if self.kind == "stop" or self.driver_holding(now):
            if self.node.now() >= self.retry_at:
                self.retry_at = self.node.now() + self.p.retry_s
                self.replan(now, "retry")
            return
        if self.driver is not None and self.driver["mode"] == "braking":
            return  # the driver's own brake is in charge, off our trajectory: plan from where it stops the arm
        why = self.blocked(now)
        if why:
            self.last_blocked = why
            self.replan(now, why)

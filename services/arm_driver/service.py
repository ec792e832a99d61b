"""Arm driver (simulation): follows joint trajectories at the control rate, publishes joint states, its plan ahead
and its mode, and honours protective stops.

Without a planner it follows the scenario's trajectory (the coverage experiments: the same motion for every
method). With one it holds its start until the planner's trajectory arrives. A trajectory that does not start where
the arm is now is refused. A protective stop (any service may ask) brakes along the current path within the joint
acceleration limits and holds; the arm moves again only once every stopping service has released it and a new
trajectory has arrived.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cease_model.arm import ArmModel
from cease_model.ssm import SsmParams, separation, speed_scale
from cease_model.trajectory import JointLimits, SampledTrajectory, brake_along, hold
from cease_runtime.bus import Message, Node, QoS

from .watchdog import Watchdog, WatchdogParams

Trajectory = Callable[[np.ndarray | float], np.ndarray]


@dataclass(frozen=True)
class ArmDriverParams:
    initial: np.ndarray
    limits: JointLimits
    scenario: Trajectory | None = None  # follow this from t = 0 (no planner)
    control_hz: float = 100.0
    plan_rate_hz: float = 10.0
    status_hz: float = 10.0
    horizon: float = 1.0
    steps: int = 10
    start_tolerance: float = 0.05  # rad: how far a new trajectory may start from the arm's configuration
    speed_tolerance: float = 0.25  # rad/s: and from its speed (about what the acceleration limit gives in 60 ms)
    watchdog: WatchdogParams | None = None
    ssm: SsmParams | None = None  # speed and separation monitoring (ISO/TS 15066) from the tracked SCEs


class ArmDriver:
    def __init__(self, node: Node, params: ArmDriverParams, arm: ArmModel) -> None:
        self.node, self.p, self.arm = node, params, arm
        self.q = np.asarray(params.initial, float).copy()
        self.qd = np.zeros_like(self.q)
        self.trajectory: Trajectory = params.scenario or hold(self.q, 0.0)
        self.trajectory_id = 0
        self.mode = "follow" if params.scenario is not None else "holding"
        self.stopped_by: dict[str, str] = {}
        self.reason = "start" if params.scenario is None else ""
        self.tau, self.k = 0.0, 1.0  # path time on the trajectory, and the speed scale (1 without SSM)
        self.sces = (np.zeros((0, 3)), np.zeros(0))
        node.subscribe("arm_planner", "main", "trajectory", "cease/arm_trajectory/v1", self.on_trajectory, QoS.COMMAND)
        node.subscribe("*", "*", "protective_stop", "cease/protective_stop/v1", self.on_stop, QoS.COMMAND)
        self.watchdog = None if params.watchdog is None else self._watch(params.watchdog)
        if params.ssm is not None:
            node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        node.timer(1.0 / params.control_hz, self.control)
        node.timer(1.0 / params.plan_rate_hz, self.publish_plan)
        node.timer(1.0 / params.status_hz, self.publish_status)

    def on_sces(self, msg: Message) -> None:
        x, radius = msg.body["x"], msg.body["radius"]
        if len(x) != len(radius):
            raise ValueError(f"radius: {len(radius)} radii for {len(x)} SCEs")
        self.sces = (x, radius)

    def _watch(self, params: WatchdogParams) -> Watchdog:
        dog = Watchdog(params)
        for s in params.streams:
            self.node.subscribe(
                s.service, s.instance, s.topic, s.schema, lambda m, n=s.name: dog.seen(n, self.node.now())
            )
        self.node.subscribe(
            "tracker", "main", "sces", "cease/sces/v1", lambda m: dog.cpe_update(m.body["cpe_total"], self.node.now())
        )
        self.node.watch_alive("*", "*", dog.liveliness)
        self.stopped_by["watchdog"] = self._event("stop", "waiting for the loop's data")
        self.mode = "holding"
        return dog

    def on_trajectory(self, msg: Message) -> None:
        b = msg.body
        if b["id"] <= self.trajectory_id:
            return  # not newer than what is being followed (a late delivery)
        if self.watchdog is not None:
            self.watchdog.plan(b["kind"], self.node.now())
        q = self.arm.check_configurations(b["q"])
        traj = SampledTrajectory(b["t0_ns"] * 1e-9, b["dt"], q)
        now = self.tau  # trajectories run on path time (the clock, unless speed scaling holds the arm back)
        gap = float(np.max(np.abs(traj(now)[0] - self.q)))
        if gap > self.p.start_tolerance:
            raise ValueError(f"q: trajectory {b['id']} is {gap:.3f} rad from the arm at its start; refused")
        jump = float(np.max(np.abs(self.k * traj.velocity(now) - self.qd)))
        if jump > self.p.speed_tolerance:
            raise ValueError(f"q: trajectory {b['id']} starts {jump:.2f} rad/s off the arm's speed; refused")
        if self.stopped_by:
            return  # held by a protective stop: the planner plans again from where the arm is once it is released
        self.trajectory, self.trajectory_id, self.mode, self.reason = traj, b["id"], "follow", b["kind"]
        self.publish_status()

    def on_stop(self, msg: Message) -> None:
        if msg.body["state"] == "stop":
            self.stop(msg.src, msg.body["reason"])
        else:
            self.release(msg.src)

    def stop(self, source: str, reason: str) -> None:
        """A protective stop requested by ``source``: brake if moving, then hold until every source released."""
        new = source not in self.stopped_by
        self.stopped_by[source] = reason
        if new and self.mode == "follow":
            self.brake(f"protective stop by {source}: {reason}")
        self.publish_status()

    def release(self, source: str) -> None:
        if self.stopped_by.pop(source, None) is not None and not self.stopped_by:
            self.reason = f"released by {source}"
        self.publish_status()

    def check_watchdog(self, now: float) -> None:
        """Stop on any fault, release once all is well for ``resume_after``; each published with its reason."""
        faults = self.watchdog.faults(now)
        held = "watchdog" in self.stopped_by
        if faults:
            self.watchdog.may_resume(now, faults)
            if not held:
                self.stop("watchdog", self._event("stop", "; ".join(faults)))
        elif held and self.watchdog.may_resume(now, faults):
            self._event("resume", "every input fresh and alive")
            self.release("watchdog")

    def _event(self, state: str, reason: str) -> str:
        body = {"state": state, "reason": reason[:200]}
        self.node.publish("watchdog", "cease/protective_stop/v1", body, QoS.COMMAND)
        return reason

    def brake(self, reason: str) -> None:
        """Stop along the current path within the acceleration limits, then hold."""
        dt, tau = 0.01, self.tau
        ahead = SampledTrajectory(tau, dt, self.trajectory(tau + dt * np.arange(int(4.0 / dt))))
        self.trajectory, self.mode, self.reason = brake_along(ahead, tau, self.p.limits), "braking", reason

    def speed_scale(self, dt: float) -> float:
        """Speed and separation monitoring: the scale the nearest SCE envelope allows, reached at ``rate``."""
        p = self.p.ssm
        caps = self.arm.capsules_at(self.q)
        ahead = self.arm.capsules_at(self.trajectory(self.tau + dt)[0])
        moved = (ahead[:, :6] - caps[:, :6]).reshape(-1, 2, 3)  # both ends of every link
        speed = float(np.max(np.linalg.norm(moved, axis=-1))) / dt
        x, radius = self.sces
        target = speed_scale(separation(x, radius, caps), speed, p)
        return float(np.clip(target, self.k - p.rate * dt, self.k + p.rate * dt))

    def control(self) -> None:
        t = self.node.now()
        if self.watchdog is not None:
            self.check_watchdog(t)
        dt = 1.0 / self.p.control_hz
        if self.p.ssm is None:
            self.tau = t
        else:
            self.k = self.speed_scale(dt)
            self.tau += self.k * dt
        q = self.trajectory(self.tau)[0]
        self.qd = (q - self.q) / dt
        self.q = q
        braked = isinstance(self.trajectory, SampledTrajectory) and self.tau >= self.trajectory.end
        if self.mode == "braking" and braked:
            self.mode = "holding"
            self.publish_status()
        body = {"q": self.q, "qd": self.qd, "path_time_ns": round(self.tau * 1e9)}
        self.node.publish("joint_state", "cease/joint_state/v1", body, QoS.COMMAND)

    def publish_plan(self) -> None:
        t0 = self.node.now_ns()
        dt = self.p.horizon / self.p.steps
        q = self.trajectory(self.tau + self.k * dt * np.arange(self.p.steps + 1))
        self.node.publish("arm_plan", "cease/arm_plan/v1", {"t0_ns": t0, "dt": dt, "q": q}, QoS.COMMAND)

    def publish_status(self) -> None:
        body = {
            "mode": self.mode,
            "trajectory_id": self.trajectory_id,
            "stopped_by": ",".join(sorted(self.stopped_by)),
            "reason": self.reason[:400],
            "speed_scale": round(self.k, 4),
        }
        self.node.publish("arm_status", "cease/arm_status/v1", body, QoS.COMMAND)

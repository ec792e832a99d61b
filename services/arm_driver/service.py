"""Arm driver: moves the arm through its backend (:mod:`.backend`: simulated, JAKA, ROS 2) at the control rate,
publishes joint states, its plan ahead and its mode, and owns protective stops, speed and separation monitoring and
the watchdog.

Without a planner it follows the cell's task (the coverage experiments: the same motion for every method). With one
it holds its start until the planner's trajectory arrives. A trajectory that does not start where the arm is now,
or arrives while a protective stop holds the arm, is refused: ``arm_status`` names its id and the reason. A
protective stop (any service may ask; the backend's own faults count as one) brakes along the current path within
the joint acceleration limits and holds; the arm moves again only once every stopping source has released it and a
new trajectory has arrived. ``arm_status`` counts the seconds stops held the arm by cause (``held_<cause>_s``,
:func:`.watchdog.hold_cause`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cease_model.arm import ArmModel
from cease_model.ssm import SsmParams, restart_held
from cease_model.ssm_directed import StopTime
from cease_model.trajectory import SampledTrajectory, scale_rate_bounds
from cease_runtime.bus import Message, Node, QoS

from .backend import ArmBackend
from .clouds import CloudPoints
from .ssm_monitor import SsmMonitor
from .watchdog import HOLDS, Watchdog, WatchdogParams, Watched, hold_cause

Trajectory = Callable[[np.ndarray | float], np.ndarray]


@dataclass(frozen=True)
class ArmDriverParams:
    task: Trajectory | None = None  # follow this from t = 0 (no planner)
    control_hz: float = 100.0
    plan_rate_hz: float = 10.0
    status_hz: float = 10.0
    horizon: float = 1.0
    steps: int = 10
    start_tolerance: float = 0.05  # rad: how far a new trajectory may start from the arm's configuration
    speed_tolerance: float = 0.25  # rad/s: and from its speed (about what the acceleration limit gives in 60 ms)
    watchdog: WatchdogParams = field(default_factory=WatchdogParams)
    ssm: SsmParams | None = None  # speed and separation monitoring (ISO/TS 15066) from the tracked SCEs
    limbs: tuple[tuple[int, int], ...] = ()  # part id pairs whose limb SSM keeps between their centres (the cell's)
    extents: dict[int, tuple[float, float, float]] = field(default_factory=dict)  # parts SSM keeps as x ∓ e
    names: dict[int, str] = field(default_factory=dict)  # part id → its name in SSM's reason (the cell's)
    boxes: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))  # the cell's known boxes (SSM's clouds)
    paddings: tuple[float, float] = (0.03, 0.05)  # m: cloud points this near a box / the arm are theirs (the planner's)


class ArmDriver:
    def __init__(
        self, node: Node, params: ArmDriverParams, arm: ArmModel, backend: ArmBackend, watched: Watched | None
    ) -> None:
        """``watched``: what the watchdog watches (``None``: no watchdog)."""
        self.node, self.p, self.arm, self.backend = node, params, arm, backend
        backend.start(node.now())
        if params.task is not None:
            backend.follow(params.task)
        self.trajectory_id = 0
        self.mode = "follow" if params.task is not None else "holding"
        self.stopped_by: dict[str, str] = {}
        self.reason = "start" if params.task is None else ""
        self.refused: tuple[int, str] = (0, "")
        self.k = 1.0  # the speed scale (1 without SSM)
        self.clear_since: float | None = None  # since when SSM allows the arm it holds still to move (restart_held)
        self.faults: list[str] = []  # the watchdog's, this control step
        self.held = dict.fromkeys(HOLDS, 0.0)  # the seconds protective stops held the arm, by cause (hold_cause)
        node.subscribe("arm_planner", "main", "trajectory", "cease/arm_trajectory/v1", self.on_trajectory, QoS.COMMAND)
        node.subscribe("*", "*", "protective_stop", "cease/protective_stop/v1", self.on_stop, QoS.COMMAND)
        self.watchdog = None if watched is None else self._watch(params.watchdog, watched)
        self.ssm: SsmMonitor | None = None
        if (p := params.ssm) is not None:
            clouds = CloudPoints(arm, params.boxes, params.paddings) if p.clouds else None
            intrusion = params.paddings[1] if p.cloud_intrusion else 0.0  # C of a point: the self filter's padding
            self.ssm = SsmMonitor(p, params.limbs, params.extents, params.names, clouds, intrusion)
            node.subscribe("tracker", "main", "sces", "cease/sces/v1", lambda m: self.ssm.keep_sces(m.body))
            if p.clouds:
                node.subscribe("perception", "*", "obstacle_cloud", "cease/obstacle_cloud/v1", self.on_cloud)
        node.timer(1.0 / params.control_hz, self.control)
        node.timer(1.0 / params.plan_rate_hz, self.publish_plan)
        node.timer(1.0 / params.status_hz, self.publish_status)

    @property
    def q(self) -> np.ndarray:
        """The arm's measured configuration (its start until the backend has measured one)."""
        r = self.backend.reading()
        return r.q if r is not None else np.full(self.arm.nq, np.nan)

    def close(self) -> None:
        self.backend.close()

    def on_cloud(self, msg: Message) -> None:
        """Keep a rig's cloud for SSM (skipped before the arm's first reading: the arm is not told from the rest)."""
        r = self.backend.reading()
        if r is not None:
            b = msg.body
            self.ssm.clouds.insert(b["rig"], b["points"], b["frame_stamp_ns"] * 1e-9, r.q, self.node.now())

    def _watch(self, params: WatchdogParams, watched: Watched) -> Watchdog:
        dog = Watchdog(params, watched)
        for s in watched.streams:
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
        if b["id"] == self.trajectory_id:
            return  # being followed already
        if b["id"] < self.trajectory_id:  # a late delivery, or a planner whose ids went back: answered, not followed
            return self.refuse(b["id"], f"older than trajectory {self.trajectory_id}, being followed")
        if self.watchdog is not None:
            self.watchdog.plan(b["kind"], self.node.now())
        q = self.arm.check_configurations(b["q"])
        traj = SampledTrajectory(b["t0_ns"] * 1e-9, b["dt"], q)
        r = self.backend.reading()
        if r is None:
            return self.refuse(b["id"], "no joint state from the arm yet")
        now = r.path_time  # trajectories run on path time (the clock, unless speed scaling holds the arm back)
        gap = float(np.max(np.abs(traj(now)[0] - r.q)))
        if gap > self.p.start_tolerance:
            self.refuse(b["id"], f"starts {gap:.3f} rad from the arm")
            raise ValueError(f"q: trajectory {b['id']} is {gap:.3f} rad from the arm at its start; refused")
        jump = float(np.max(np.abs(self.k * traj.velocity(now) - r.qd)))
        if jump > self.p.speed_tolerance:
            self.refuse(b["id"], f"starts {jump:.2f} rad/s off the arm's speed")
            raise ValueError(f"q: trajectory {b['id']} starts {jump:.2f} rad/s off the arm's speed; refused")
        if self.stopped_by:  # the planner plans again from where the arm is once it is released
            return self.refuse(b["id"], f"held by a protective stop ({', '.join(sorted(self.stopped_by))})")
        self.backend.follow(traj)
        self.trajectory_id, self.mode, self.reason = b["id"], "follow", b["kind"]
        self.publish_status()

    def refuse(self, trajectory_id: int, reason: str) -> None:
        """Answer a refused trajectory in ``arm_status`` (its id and why), at once."""
        self.refused = (trajectory_id, reason)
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
        faults = self.faults = self.watchdog.faults(now)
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
        self.backend.stop()
        self.mode, self.reason = "braking", reason

    def speed_scale(self, dt: float) -> float:
        """Speed and separation monitoring: the scale SSM allows (:class:`.ssm_monitor.SsmMonitor`) with the stopping
        time from the speed it allows (:class:`~cease_model.ssm_directed.StopTime`), held at 0 for
        ``restart_delay`` after it stopped the arm, changing as fast as the joints' accelerations allow
        (:func:`~cease_model.trajectory.scale_rate_bounds`; rising at most at ``rate``); its limit counted while the
        arm follows a trajectory."""
        p, r, limits = self.p.ssm, self.backend.reading(), self.backend.limits
        path = self.backend.ahead(dt, 2)  # at full speed: the scale applies to this
        speed, curve = (path[1] - path[0]) / dt, (path[2] - 2 * path[1] + path[0]) / dt**2
        pace = np.abs(speed)
        excess = np.maximum(np.abs(r.qd) - self.k * pace, 0.0)  # a real arm slows behind its command
        t_s = StopTime(p.onset, excess / limits.acceleration, pace / limits.acceleration)  # the brake from k
        target = self.ssm.scale(self.arm.capsules_at(r.q), self.arm.capsules_at(path[1]), dt, t_s, self.node.now())
        if self.mode == "follow" and pace.max() > 0.0:  # at rest on its path nothing is lost
            self.ssm.account(dt)
        target, self.clear_since = restart_held(target, self.k, self.clear_since, self.node.now(), p.restart_delay)
        lo, hi = scale_rate_bounds(speed, curve, self.k, limits.acceleration)
        return float(np.clip(target, max(self.k + lo * dt, 0.0), min(self.k + min(hi, p.rate) * dt, 1.0)))

    def check_backend(self) -> None:
        """The backend's own faults (connection, stale status, emergency stop) stop the arm until they clear."""
        fault = self.backend.fault()
        if fault is not None and self.stopped_by.get("arm") != fault:
            self.stop("arm", fault)
        elif fault is None and "arm" in self.stopped_by:
            self.release("arm")

    def control(self) -> None:
        t = self.node.now()
        if self.watchdog is not None:
            self.check_watchdog(t)
        self.check_backend()
        dt = 1.0 / self.p.control_hz
        if self.stopped_by:
            self.held[hold_cause(self.stopped_by, self.faults)] += dt
        if self.p.ssm is not None and self.backend.reading() is not None:
            self.k = self.speed_scale(dt)
            self.backend.set_speed_scale(self.k)
        self.backend.step(t, dt)
        if self.mode == "braking" and self.backend.stopped():
            self.mode = "holding"
            self.publish_status()
        r = self.backend.reading()
        if r is None:
            return  # nothing measured yet: no joint state (the watchdogs of the other services see that)
        body = {"q": r.q, "qd": r.qd, "path_time_ns": round(r.path_time * 1e9)}
        self.node.publish("joint_state", "cease/joint_state/v1", body, QoS.COMMAND)

    def publish_plan(self) -> None:
        t0 = self.node.now_ns()
        dt = self.p.horizon / self.p.steps
        q = self.backend.ahead(self.k * dt, self.p.steps)
        self.node.publish("arm_plan", "cease/arm_plan/v1", {"t0_ns": t0, "dt": dt, "q": q}, QoS.COMMAND)

    def publish_status(self) -> None:
        body = {
            "mode": self.mode,
            "trajectory_id": self.trajectory_id,
            "stopped_by": ",".join(sorted(self.stopped_by)),
            "reason": self.reason[:400],
            "speed_scale": round(self.k, 4),
            "refused_id": self.refused[0],
            "refused_reason": self.refused[1][:400],
            **{f"held_{cause}_s": round(s, 3) for cause, s in self.held.items()},
            **(self.ssm.fields() if self.ssm is not None else {}),
        }
        self.node.publish("arm_status", "cease/arm_status/v1", body, QoS.COMMAND)

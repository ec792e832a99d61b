"""Scheduler: runs the chosen camera policy (``cease``, ``tcp``, ``fixed``) on the tracker's state and the arm's
plan, and publishes a vision-state trajectory per rig.

Event-driven (issue 16): it plans as soon as new SCEs arrive, at most ``rate_hz`` times a second (the first SCEs at
least 0.75 of a period after the last plan; on Zenoh a backlog keeps only the newest SCEs), and a heartbeat every
half period plans when there was no plan for 1.1 periods (the tracker late: the commands keep coming every 160 ms
at most, inside the watchdog's 180 ms, and the arm's plan still moves the TCP policy's target)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cease_model.arm import ArmModel
from cease_model.coos import Coos, PlanningInput
from cease_model.policies import make_policy
from cease_model.safe_region import SafeRegionUpdate
from cease_model.sce import SCEs
from cease_runtime.bus import Message, Node, QoS


@dataclass(frozen=True)
class SchedulerParams:
    rigs: tuple[str, ...]
    policy: str = "cease"
    rate_hz: float = 10.0  # most plans per second
    fixed_point: np.ndarray | None = None


class Scheduler:
    def __init__(self, node: Node, params: SchedulerParams, arm: ArmModel, coos: Coos) -> None:
        self.node, self.p, self.arm, self.coos = node, params, arm, coos
        self.policy = make_policy(params.policy, coos, params.fixed_point, score=False)
        self.sces = SCEs.empty()
        self.regions: dict[str, SafeRegionUpdate] = {}
        self.angles: dict[str, np.ndarray] = {}
        self.plan: tuple[int, float, np.ndarray] | None = None
        self.frame_stamp_ns = -1
        self.planned = -np.inf  # s: when the last plan went out
        node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        node.subscribe("tracker", "main", "safe_region/*", "cease/safe_region/v1", self.on_region)
        node.subscribe("arm_driver", "main", "arm_plan", "cease/arm_plan/v1", self.on_plan, QoS.COMMAND)
        node.subscribe("servo_driver", "*", "head_angles", "cease/head_angles/v1", self.on_angles)
        node.timer(0.5 / params.rate_hz, self.heartbeat)

    def _rig(self, name: str) -> int:
        if name not in self.p.rigs:
            raise ValueError(f"rig: unknown rig {name!r}")
        return self.p.rigs.index(name)

    def on_sces(self, msg: Message) -> None:
        b = msg.body
        k = len(b["ids"])
        self.sces = SCEs(b["x"], b["o"], b["v"], b["w"], b["cov"], b["u"], b["radius"], np.zeros(k, bool))
        self.frame_stamp_ns = b["frame_stamp_ns"]
        if self.node.now() - self.planned >= 0.75 / self.p.rate_hz:
            self.tick()

    def heartbeat(self) -> None:
        if self.node.now() - self.planned >= 1.1 / self.p.rate_hz:
            self.tick()

    def on_region(self, msg: Message) -> None:
        r = self._rig(msg.body["rig"])
        grid = self.coos.grids[r]
        depth, reason, source = msg.body["depth"], msg.body["reason"], msg.body["source"]
        if not (len(depth) == len(reason) == len(source) == grid.size):
            raise ValueError(f"depth: {len(depth)} cells, the grid has {grid.size}")
        self.regions[msg.body["rig"]] = SafeRegionUpdate(depth.astype(float), reason.astype(int), source.astype(int))

    def on_plan(self, msg: Message) -> None:
        self.plan = (msg.body["t0_ns"], msg.body["dt"], self.arm.check_configurations(msg.body["q"]))

    def on_angles(self, msg: Message) -> None:
        r = self._rig(msg.body["rig"])
        self.angles[msg.body["rig"]] = self.coos.rigs[r].check_states(msg.body["angles"], "angles")

    def horizon_configurations(self, now_ns: int) -> np.ndarray:
        """The arm's plan resampled at the planner's steps from now (held at its last configuration)."""
        t0, dt, q = self.plan
        t = (now_ns - t0) * 1e-9 + self.coos.params.dt * np.arange(self.coos.params.steps + 1)
        grid = dt * np.arange(len(q))
        return np.stack([np.interp(t, grid, q[:, k]) for k in range(q.shape[1])], axis=-1)

    def tick(self) -> None:
        if self.plan is None or len(self.angles) < len(self.p.rigs) or len(self.regions) < len(self.p.rigs):
            return
        now = self.node.now_ns()
        self.planned = now * 1e-9
        q = self.horizon_configurations(now)
        inp = PlanningInput(
            vision_states=np.stack([self.angles[r] for r in self.p.rigs]),
            arm_caps=self.arm.capsule_segments(q),
            tcp=self.arm.tcp_positions(q),
            sces=self.sces,
            safe_regions=tuple(self.regions[r] for r in self.p.rigs),
        )
        plan = self.policy.plan(inp)
        for r, rig in enumerate(self.p.rigs):
            self.node.publish(
                f"vision_trajectory/{rig}",
                "cease/vision_trajectory/v1",
                {
                    "rig": rig,
                    "policy": self.p.policy,
                    "t0_ns": now,
                    "dt": self.coos.params.dt,
                    "states": plan.states[r],
                    "frame_stamp_ns": self.frame_stamp_ns,
                },
                QoS.COMMAND,
            )

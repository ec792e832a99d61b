"""Arm driver (simulation): follows the scenario's joint trajectory, publishes joint states and its plan ahead."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cease_runtime.bus import Node, QoS
from cease_sim.scenario import ArmTrajectory


@dataclass(frozen=True)
class ArmDriverParams:
    trajectory: ArmTrajectory
    rate_hz: float = 50.0
    plan_rate_hz: float = 10.0
    horizon: float = 1.0
    steps: int = 10


class ArmDriver:
    def __init__(self, node: Node, params: ArmDriverParams) -> None:
        self.node, self.p = node, params
        node.timer(1.0 / params.rate_hz, self.publish_state)
        node.timer(1.0 / params.plan_rate_hz, self.publish_plan)

    def publish_state(self) -> None:
        t = self.node.now()
        q = self.p.trajectory(t)[0]
        qd = (self.p.trajectory(t + 1e-3)[0] - q) / 1e-3
        self.node.publish("joint_state", "cease/joint_state/v1", {"q": q, "qd": qd}, QoS.COMMAND)

    def publish_plan(self) -> None:
        t0 = self.node.now_ns()
        dt = self.p.horizon / self.p.steps
        q = self.p.trajectory(t0 * 1e-9 + dt * np.arange(self.p.steps + 1))
        self.node.publish("arm_plan", "cease/arm_plan/v1", {"t0_ns": t0, "dt": dt, "q": q}, QoS.COMMAND)

"""Servo driver (one per rig): follows the scheduler's vision-state trajectory and publishes the head's angles.
A new trajectory's goal is commanded on arrival; a ``rate_hz`` cycle then follows it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cease_runtime.bus import Message, Node, QoS

from .head import PanTiltHead


@dataclass(frozen=True)
class ServoDriverParams:
    rig: str
    rate_hz: float = 50.0
    publish_hz: float = 50.0


class ServoDriver:
    def __init__(self, node: Node, params: ServoDriverParams, head: PanTiltHead) -> None:
        self.node, self.p, self.head = node, params, head
        self.trajectory: tuple[int, float, np.ndarray] | None = None
        node.subscribe(
            "scheduler",
            "main",
            f"vision_trajectory/{params.rig}",
            "cease/vision_trajectory/v1",
            self.on_trajectory,
            QoS.COMMAND,
        )
        node.timer(1.0 / params.rate_hz, self.tick)
        node.timer(1.0 / params.publish_hz, self.publish)

    def close(self) -> None:
        """Torque off and release the port when the head has them (the serial head)."""
        close = getattr(self.head, "close", None)
        if close is not None:
            close()

    def on_trajectory(self, msg: Message) -> None:
        b = msg.body
        if b["rig"] != self.p.rig:
            raise ValueError(f"rig: trajectory for {b['rig']!r} on {self.p.rig!r}'s key")
        states = np.asarray(b["states"], float)
        lo, hi = self.head.lower, self.head.upper
        if np.any(states < lo - 1e-9) or np.any(states > hi + 1e-9):
            raise ValueError(f"states: outside the head's range [{lo.tolist()}, {hi.tolist()}] rad; refused")
        self.trajectory = (b["t0_ns"], b["dt"], states)
        self.head.command(np.clip(self.goal(), lo, hi))  # at once (the serial head writes it in its next cycle)

    def goal(self) -> np.ndarray | None:
        if self.trajectory is None:
            return None
        t0, dt, states = self.trajectory
        x = (self.node.now_ns() - t0) * 1e-9 / dt
        j = np.clip(x, 0, len(states) - 1)
        lo = int(np.floor(j))
        hi = min(lo + 1, len(states) - 1)
        return states[lo] + (j - lo) * (states[hi] - states[lo])

    def tick(self) -> None:
        goal = self.goal()
        if goal is not None:
            self.head.command(np.clip(goal, self.head.lower, self.head.upper))
        self.head.step(1.0 / self.p.rate_hz)

    def publish(self) -> None:
        now = self.node.now_ns()
        flags = 0
        for error in getattr(self.head, "errors", {}).values():
            flags |= int(error)  # overload, overheat, voltage … as the servos report them
        faults = sum(getattr(self.head, "faults", {}).values())
        body = {
            "rig": self.p.rig,
            "angles": self.head.read(),
            "read_ns": now,
            "servo_errors": flags,
            "bus_faults": faults,
        }
        self.node.publish("head_angles", "cease/head_angles/v1", body)
        truth = getattr(self.head, "truth", None)
        if truth is not None:
            self.node.publish("head_truth", "cease/head_truth/v1", {"rig": self.p.rig, "angles": truth()})

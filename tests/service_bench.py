"""The bench the services' tests share: one service alone on a lockstep bus, fed hand-made messages (not a whole
cell)."""

import numpy as np

from cease_model.parts import part_label
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from cease_sim.cell import Cell

Q = np.array([-0.8, 0.9, -1.5, 0.6, -1.57, 0.0])
BODY = part_label(0, 0)


class Bench:
    """One service under test on a lockstep bus, with feeder nodes and a log of what it publishes."""

    def __init__(self, cell: Cell, name: str, instance: str) -> None:
        self.bus = LockstepTransport()
        self.cell = cell
        self.service = cell.build(name, instance, Node(self.bus, "sim", name, instance))
        self.feeders: dict[str, Node] = {}

    def feed(self, at: float, service: str, instance: str, topic: str, schema: str, body: dict) -> None:
        node = self.feeders.setdefault(f"{service}/{instance}", Node(self.bus, "sim", service, instance))
        self.bus.at(round(at * 1e9), lambda: node.publish(topic, schema, body, QoS.COMMAND))

    def pose(self, rig: str, angles=(0.0, 0.0)) -> None:
        """At 10 ms: ``rig``'s head at ``angles`` and the arm still at :data:`Q` (what perception needs first)."""
        self.feed(0.01, "servo_driver", rig, "head_angles", "cease/head_angles/v1", head_angles(rig, angles))
        self.feed(0.01, "arm_driver", "main", "joint_state", "cease/joint_state/v1", {"q": Q, "qd": np.zeros(6)})

    def frame(self, at: float, rig: str, depth: np.ndarray, labels: np.ndarray) -> None:
        """The sim world's frame of ``rig`` at ``at`` s."""
        body = {"rig": rig, "depth": depth, "labels": labels}
        self.feed(at, "sim_world", "main", f"frame/{rig}", "cease/frame/v1", body)

    def published(self, topic: str, schema: str, until: float) -> list:
        seen: list = []
        Node(self.bus, "sim", "test", f"w{len(self.feeders)}").subscribe(
            "*", "*", topic, schema, seen.append, QoS.COMMAND
        )
        self.bus.run_until(until)
        return seen


def head_angles(rig: str, angles) -> dict:
    """A servo driver's ``head_angles`` body for ``rig``."""
    return {"rig": rig, "angles": np.asarray(angles, float), "read_ns": 0, "servo_errors": 0, "bus_faults": 0}

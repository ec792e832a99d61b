"""Sim world: people, table and arm ray-cast into a noisy depth image per rig per frame, plus ground truth.

It alone (with the metric) sees ground truth: the people's shapes, the heads' true angles, the part labels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cease_model.arm import ArmModel
from cease_model.depth_processing import arm_capsules
from cease_model.raycast import noisy_frame, render_depth
from cease_runtime.bus import Message, Node
from cease_sim.human import PARTS
from cease_sim.scenario import Scenario
from services.sim_world.rigs import SimRig

ARM_LABEL = 200
BOX_LABEL = 100
_NO_NOISE = np.zeros((0, 0), np.float32)


@dataclass(frozen=True)
class SimWorldParams:
    scenario: Scenario  # the people and the arm's start
    rigs: tuple[SimRig, ...]  # the cell's rigs (their cameras) and boxes, from the cell description
    boxes: np.ndarray
    seed: int = 0
    # the heads' true angles come from here (emulated Feetech buses) instead of the servo drivers' head_truth
    truth_source: Callable[[str], np.ndarray] | None = None


def scene_shapes(
    scenario: Scenario, t: float, arm: ArmModel, q: np.ndarray, boxes: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """What the cameras see at ``t`` with the arm at ``q``: the people's and the arm's capsules, their labels, the
    boxes and theirs (:func:`~cease_model.raycast.render_depth`'s shapes)."""
    people, labels = scenario.shapes(t)
    arm_caps = arm_capsules(arm, q)
    caps = np.concatenate([people, arm_caps])
    cap_labels = np.concatenate([labels, np.full(len(arm_caps), ARM_LABEL)])
    return caps, cap_labels, boxes, np.full(len(boxes), BOX_LABEL)


class SimWorld:
    def __init__(self, node: Node, params: SimWorldParams, arm: ArmModel) -> None:
        self.node, self.p, self.arm = node, params, arm
        sc = params.scenario
        self.rng = np.random.default_rng([params.seed, 1])
        self.q = sc.arm(0.0)[0]
        self.truth = {r.name: r.initial.copy() for r in params.rigs}
        node.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state)
        if params.truth_source is None:
            node.subscribe("servo_driver", "*", "head_truth", "cease/head_truth/v1", self.on_head)
        node.timer(1.0 / params.rigs[0].rate_hz, self.frame)

    def close(self) -> None:
        """Release what the truth source holds (emulated buses and their ports)."""
        close = getattr(self.p.truth_source, "close", None)
        if close is not None:
            close()

    def on_joint_state(self, msg: Message) -> None:
        self.q = self.arm.check_configurations(msg.body["q"])[0]

    def on_head(self, msg: Message) -> None:
        rig = msg.body["rig"]
        if rig not in self.truth:
            raise ValueError(f"rig: unknown rig {rig!r}")
        self.truth[rig] = msg.body["angles"]

    def render(self, t: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Noise-free depth and label images of every rig at time ``t``."""
        shapes = scene_shapes(self.p.scenario, t, self.arm, self.q, self.p.boxes)
        out = []
        for rig in self.p.rigs:
            if self.p.truth_source is not None:
                self.truth[rig.name] = self.p.truth_source(rig.name)
            rot, centre = rig.geometry.camera_pose(self.truth[rig.name])
            out.append(render_depth(rig.camera, rot, centre, *shapes, rig.geometry.far))
        return out

    def frame(self) -> None:
        sc = self.p.scenario
        images = self.render(self.node.now())
        n_parts = len(sc.people) * len(PARTS)
        counts = np.zeros((len(self.p.rigs), n_parts), np.int32)
        for r, (rig, (depth, labels)) in enumerate(zip(self.p.rigs, images, strict=True)):
            noise = self.rng.standard_normal(depth.shape, dtype=np.float32) if rig.noise else _NO_NOISE
            factors = rig.camera.depth_noise_factors()
            noisy = noisy_frame(depth, labels, noise, *factors, rig.geometry.near, counts[r], len(PARTS))
            self.node.publish(
                f"frame/{rig.name}", "cease/frame/v1", {"rig": rig.name, "depth": noisy, "labels": labels}
            )
        self.node.publish("ground_truth", "cease/ground_truth/v1", {"counts": counts})

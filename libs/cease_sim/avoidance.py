"""The paper's avoidance experiments in simulation: a hand held still on the arm's path (positions A–D), and the
contact metric (ground truth: the arm's link capsules against every body part's capsules).

A trial succeeds when the arm reaches its last waypoint and never touches a person.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from cease_model.arm import ArmModel
from cease_model.scene_kernels import segment_clearance
from cease_runtime.bus import Message, Node, QoS

from .human import PARTS, part_label
from .reach import reaching_person
from .scenario import Scenario

MOVING_RAD_S = 0.01  # the arm moves while some joint turns faster than this (contacts, progress, SSM-truth metrics)

# fraction of the arm's sweep (its first joint, from the start to the goal) at which the hand is held
POSITIONS = {"A": 0.2, "B": 0.4, "C": 0.6, "D": 0.8}
FLOOR_Z = -0.75  # the floor under the 0.75 m table
RH = part_label(0, PARTS.index("RH"))


def hand_target(scenario: Scenario, arm: ArmModel, fraction: float) -> np.ndarray:
    """The end effector's position at ``fraction`` of the straight joint-space move between the first and the last
    waypoint (the arm's path when nothing is in the way)."""
    w = scenario.arm.waypoints
    return arm.tcp_positions(w[0] + fraction * (w[-1] - w[0]))[0]


def avoidance_scenario(
    base: Scenario, arm: ArmModel, position: str, rng: np.random.Generator, jitter: float
) -> tuple[Scenario, np.ndarray]:
    """``base`` with one operator holding the right hand at ``position`` (± ``jitter`` m in x, y, z)."""
    if position not in POSITIONS:
        raise ValueError(f"--positions: unknown position {position!r}; expected some of {', '.join(POSITIONS)}")
    target = hand_target(base, arm, POSITIONS[position]) + rng.uniform(-jitter, jitter, 3)
    person = reaching_person("operator", target, FLOOR_Z)
    return replace(base, people=(person,), name=f"{base.name}-{position}"), target


def people_clearance(arm_caps: np.ndarray, people: np.ndarray) -> float:
    """Smallest surface distance between any arm capsule and any body capsule (negative: they overlap; ∞: no one)."""
    if not len(people):
        return float("inf")
    axes = np.ascontiguousarray(arm_caps[None, :, :6].reshape(1, -1, 2, 3), dtype=float)
    gaps = segment_clearance(axes, np.ascontiguousarray(people[None], dtype=float))[0] - arm_caps[:, 6]
    return float(gaps.min())


@dataclass
class ContactMetric:
    """Ground truth of an arm run: clearance to the people, contacts, the goal, the planner's trajectories."""

    node: Node
    scenario: Scenario
    arm: ArmModel
    goal_tolerance: float = 0.02
    min_pixels: int = 20
    look_until: float = 2.0  # s: "the hand was seen at the start" means within this time
    clearance: list[tuple[float, float]] = field(default_factory=list)
    moving: list[bool] = field(default_factory=list)  # per joint state: some joint turns faster than MOVING_RAD_S
    tcp: list[np.ndarray] = field(default_factory=list)
    original_tcp: np.ndarray | None = None
    events: list[tuple[float, str]] = field(default_factory=list)  # (time, kind) of each new planner trajectory
    reached_at: float | None = None
    hand_seen_early: bool = False
    cpe: list[tuple[float, float]] = field(default_factory=list)
    out: Path | None = None  # a deployment's contact metric service writes its summary here on close

    def close(self) -> None:
        if self.out is not None:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            report = {**self.summary(), "contacts": int(sum(c < 0 for _, c in self.clearance))}
            self.out.write_text(json.dumps(report) + "\n")

    def __post_init__(self) -> None:
        n = self.node
        n.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND)
        n.subscribe("arm_planner", "main", "trajectory", "cease/arm_trajectory/v1", self.on_trajectory, QoS.COMMAND)
        n.subscribe("arm_planner", "main", "original", "cease/arm_trajectory/v1", self.on_original, QoS.COMMAND)
        n.subscribe("sim_world", "main", "ground_truth", "cease/ground_truth/v1", self.on_truth)
        n.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        self._seen_ids: set[int] = set()

    def on_joint_state(self, msg: Message) -> None:
        t, q = msg.stamp_ns * 1e-9, msg.body["q"]
        people, _ = self.scenario.shapes(t)
        self.clearance.append((t, people_clearance(self.arm.capsules_at(q), people)))
        self.moving.append(bool(np.abs(msg.body["qd"]).max() > MOVING_RAD_S))
        self.tcp.append(self.arm.tcp_positions(q)[0])
        if self.reached_at is None and np.max(np.abs(q - self.scenario.arm.waypoints[-1])) <= self.goal_tolerance:
            self.reached_at = t

    def on_trajectory(self, msg: Message) -> None:
        if msg.body["id"] not in self._seen_ids:
            self._seen_ids.add(msg.body["id"])
            self.events.append((msg.stamp_ns * 1e-9, msg.body["kind"]))

    def count(self, kind: str) -> int:
        return sum(k == kind for _, k in self.events)

    def on_original(self, msg: Message) -> None:
        segment = self.arm.tcp_positions(msg.body["q"])
        self.original_tcp = segment if self.original_tcp is None else np.concatenate([self.original_tcp, segment])

    def on_truth(self, msg: Message) -> None:
        if msg.stamp_ns * 1e-9 <= self.look_until and msg.body["counts"].shape[1] >= RH:
            self.hand_seen_early |= bool((msg.body["counts"][:, RH - 1] >= self.min_pixels).any())

    def on_sces(self, msg: Message) -> None:
        self.cpe.append((msg.stamp_ns * 1e-9, float(msg.body["cpe_total"])))

    @property
    def min_clearance(self) -> float:
        return min((c for _, c in self.clearance), default=float("inf"))

    @property
    def contact_s(self) -> float:
        """Time in contact (joint-state periods with negative clearance)."""
        if len(self.clearance) < 2:
            return 0.0
        dt = (self.clearance[-1][0] - self.clearance[0][0]) / (len(self.clearance) - 1)
        return dt * sum(c < 0 for _, c in self.clearance)

    @property
    def contact_moving_s(self) -> float:
        """Time in contact while the arm moves (a person touching a standing arm is not counted here)."""
        if len(self.clearance) < 2:
            return 0.0
        dt = (self.clearance[-1][0] - self.clearance[0][0]) / (len(self.clearance) - 1)
        return dt * sum(c < 0 and m for (_, c), m in zip(self.clearance, self.moving, strict=True))

    @property
    def success(self) -> bool:
        return self.reached_at is not None and self.min_clearance >= 0.0

    def summary(self) -> dict:
        return {
            "success": self.success,
            "reached_at_s": None if self.reached_at is None else round(self.reached_at, 2),
            "min_clearance_m": round(self.min_clearance, 4),
            "contact_s": round(self.contact_s, 3),
            "contact_moving_s": round(self.contact_moving_s, 3),
            "replans": self.count("replan"),
            "stops": self.count("stop"),
            "hand_seen_early": self.hand_seen_early,
        }

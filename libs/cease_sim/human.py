"""People made of capsules and spheres, with the five tracked parts of the paper: Body, RA, RH, LA, LH.

Person frame: x forward (the way the person faces), y left, z up, origin between the feet. Arm angles (degrees in
the scenario): ``shoulder`` flexion (0 hanging, 90 pointing forward), ``abduction`` sideways, ``elbow`` flexion.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from cease_model.geometry import rot_z
from cease_model.parts import PARTS, part_label

from .motion import Motion

__all__ = ["PARTS", "Person", "part_label"]


@dataclass(frozen=True)
class Person:
    """A person's build and motions."""

    name: str
    position: np.ndarray
    yaw: float
    height: float
    sway: Motion | None
    arms: dict[str, dict[str, Motion]]

    @cached_property
    def _rotation(self) -> np.ndarray:
        return rot_z(np.array(self.yaw))

    def shapes(self, t: float, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Capsules ``(N, 7)`` (spheres have equal ends) in the world and their labels at time ``t``."""
        s = self.height / 1.75
        base = self.position + (self.sway(t) if self.sway is not None else 0.0)
        rot = self._rotation

        def world(p: np.ndarray) -> np.ndarray:
            return base + rot @ np.asarray(p, dtype=float)

        hip, neck, head = world([0, 0, 0.95 * s]), world([0, 0, 1.45 * s]), world([0, 0, 1.62 * s])
        body = part_label(index, 0)
        caps = [
            (hip, neck, 0.16 * s, body),
            (head, head, 0.11 * s, body),
            (world([0, 0.1 * s, 0.05]), hip, 0.08 * s, body),
            (world([0, -0.1 * s, 0.05]), hip, 0.08 * s, body),
        ]
        for side, sign, arm_part, hand_part in (("right", -1.0, 1, 2), ("left", 1.0, 3, 4)):
            motions = self.arms.get(side, {})
            flex = np.deg2rad(float(motions["shoulder"](t))) if "shoulder" in motions else 0.0
            abd = np.deg2rad(float(motions["abduction"](t))) if "abduction" in motions else 0.0
            elbow = np.deg2rad(float(motions["elbow"](t))) if "elbow" in motions else 0.0
            shoulder = np.array([0, sign * 0.2 * s, 1.42 * s])
            upper = np.array([np.sin(flex) * np.cos(abd), sign * np.sin(abd), -np.cos(flex) * np.cos(abd)])
            fore = np.array(
                [np.sin(flex + elbow) * np.cos(abd), sign * np.sin(abd), -np.cos(flex + elbow) * np.cos(abd)]
            )
            elbow_p = shoulder + 0.30 * s * upper
            wrist = elbow_p + 0.26 * s * fore
            hand = wrist + 0.06 * s * fore
            arm_label, hand_label = part_label(index, arm_part), part_label(index, hand_part)
            caps += [
                (world(shoulder), world(elbow_p), 0.05 * s, arm_label),
                (world(elbow_p), world(wrist), 0.045 * s, arm_label),
                (world(hand), world(hand), 0.05 * s, hand_label),
            ]
        arr = np.array([np.concatenate([a, b, [r]]) for a, b, r, _ in caps])
        return arr, np.array([lab for *_, lab in caps], dtype=np.int64)

"""A person who holds a hand still at a point: where to stand and the arm angles that put the hand there."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from .human import Person
from .motion import Motion


def _constant(value: float) -> Motion:
    return Motion.from_spec({"type": "constant", "value": float(value)}, "reach")


def _hand(person: Person, side: str) -> np.ndarray:
    caps, labels = person.shapes(0.0, 0)
    part = 2 if side == "right" else 4
    return caps[labels == 1 + part][0, :3]


def arm_angles_to(person: Person, side: str, target: np.ndarray) -> np.ndarray | None:
    """Shoulder flexion, abduction and elbow angles (degrees) that put ``person``'s ``side`` hand centre at
    ``target`` (within 5 mm), or ``None`` if it is out of reach."""

    def hand(angles: np.ndarray) -> np.ndarray:
        arm = {"shoulder": _constant(angles[0]), "abduction": _constant(angles[1]), "elbow": _constant(angles[2])}
        return _hand(replace(person, arms={**person.arms, side: arm}), side)

    fit = least_squares(
        lambda a: hand(a) - target,
        x0=np.array([60.0, 0.0, 20.0]),
        bounds=([-20.0, -30.0, 10.0], [170.0, 80.0, 140.0]),
    )
    return fit.x if np.linalg.norm(fit.fun) < 0.005 else None


def holding_still(person: Person, side: str, angles: np.ndarray) -> Person:
    arm = {"shoulder": _constant(angles[0]), "abduction": _constant(angles[1]), "elbow": _constant(angles[2])}
    return replace(person, arms={**person.arms, side: arm})


def reaching_person(name: str, target: np.ndarray, floor_z: float, height: float = 1.75, side: str = "right") -> Person:
    """A person facing the arm's base who holds the ``side`` hand's centre at ``target``: standing on the line from
    the base through the target, as close as the arm's reach allows with the elbow a little bent."""
    target = np.asarray(target, float)
    out = target[:2] / max(np.linalg.norm(target[:2]), 1e-9)  # horizontal, away from the base
    yaw = float(np.arctan2(-out[1], -out[0]))  # facing the base
    right = np.array([-out[1], out[0]])  # the person's right (they face the base)
    shoulder_y = 0.2 * height / 1.75 * (-1.0 if side == "right" else 1.0)
    for distance in np.linspace(0.42, 0.2, 12):  # the arm nearly stretched, else bent more
        feet = np.r_[target[:2] + out * distance + right * shoulder_y, floor_z]
        person = Person(name, feet, yaw, height, None, {})
        angles = arm_angles_to(person, side, target)
        if angles is not None:
            return holding_still(person, side, angles)
    raise ValueError(f"target: no standing position on the floor at z = {floor_z} reaches {target.tolist()}")

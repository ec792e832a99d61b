"""People made of capsules and spheres, with the five tracked parts of the paper: Body, RA, RH, LA, LH.

Person frame: x forward (the way the person faces), y left, z up, origin between the feet. Arm angles (degrees in
the scenario): ``shoulder`` flexion (0 hanging, 90 pointing forward), ``abduction`` sideways, ``elbow`` flexion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np

from cease_model.geometry import rot_z
from cease_model.parts import PARTS, part_label, rest_label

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
        local = [[0, 0, 0.95 * s], [0, 0, 1.45 * s], [0, 0, 1.62 * s], [0, 0.1 * s, 0.05], [0, -0.1 * s, 0.05]]
        for side, sign in (("right", -1.0), ("left", 1.0)):
            motions = self.arms.get(side, {})
            flex, abd, elbow = (
                math.radians(float(motions[joint](t))) if joint in motions else 0.0
                for joint in ("shoulder", "abduction", "elbow")
            )
            shoulder = (0.0, sign * 0.2 * s, 1.42 * s)
            upper = (math.sin(flex) * math.cos(abd), sign * math.sin(abd), -math.cos(flex) * math.cos(abd))
            fore = (
                math.sin(flex + elbow) * math.cos(abd),
                sign * math.sin(abd),
                -math.cos(flex + elbow) * math.cos(abd),
            )
            elbow_p = [a + 0.30 * s * b for a, b in zip(shoulder, upper, strict=True)]
            wrist = [a + 0.26 * s * b for a, b in zip(elbow_p, fore, strict=True)]
            local += [shoulder, elbow_p, wrist, [a + 0.06 * s * b for a, b in zip(wrist, fore, strict=True)]]
        # one stacked product: bit for bit each point's ``rot @ p``
        world = base + (self._rotation @ np.array(local, dtype=float)[:, :, None])[:, :, 0]
        caps = np.concatenate([world[_CAP_ENDS[:, 0]], world[_CAP_ENDS[:, 1]], _CAP_RADII[:, None] * s], axis=1)
        return caps, _cap_labels(index)


# The capsules of :meth:`Person.shapes`: end points (indices into its points: hip, neck, head, right and left foot,
# then per arm — right, left — shoulder, elbow, wrist, hand), radii at height 1.75 m and part indices (of PARTS; −1:
# the head and legs, no tracked part — the Body is the torso, as a pose detector's is the shoulders' and hips' middle).
_CAP_ENDS = np.array([[0, 1], [2, 2], [3, 0], [4, 0], [5, 6], [6, 7], [8, 8], [9, 10], [10, 11], [12, 12]])
_CAP_RADII = np.array([0.16, 0.11, 0.08, 0.08, 0.05, 0.045, 0.05, 0.05, 0.045, 0.05])
_CAP_PARTS = np.array([0, -1, -1, -1, 1, 1, 2, 3, 3, 4])


@cache
def _cap_labels(index: int) -> np.ndarray:
    """Person ``index``'s capsule labels (read-only: shared by every call; :func:`rest_label` for the head and legs)."""
    labels = np.array([part_label(index, int(k)) if k >= 0 else rest_label(index) for k in _CAP_PARTS], dtype=np.int64)
    labels.flags.writeable = False
    return labels

"""Camera policies behind one interface: ``cease`` (COOS), and the paper's baselines ``tcp`` and ``fixed``.

Each returns a :class:`~cease_model.coos.VisionPlan` scored with the same COOS objective, so a caller switches
policy by name and compares CPEs on equal terms.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from .candidates import servo_follow
from .checks import as_finite
from .coos import Coos, PlanningInput, VisionPlan


class Policy(Protocol):
    name: str

    def plan(self, inp: PlanningInput) -> VisionPlan: ...


@dataclass(frozen=True)
class CeasePolicy:
    """COOS search over candidate trajectories of both rigs (paper Alg. 1)."""

    coos: Coos
    name: str = "cease"

    def plan(self, inp: PlanningInput) -> VisionPlan:
        return self.coos.plan(inp)


def _scored(coos: Coos, inp: PlanningInput, states: np.ndarray, score: bool) -> VisionPlan:
    """A baseline's plan, scored with the COOS objective when ``score`` (else objective NaN, CPE zeros)."""
    if score:
        return coos.evaluate(inp, states)
    times = coos.params.dt * np.arange(coos.params.steps + 1)
    return VisionPlan(times, states, float("nan"), np.zeros(coos.params.steps), 0, 0)


@dataclass(frozen=True)
class FixedPolicy:
    """Baseline ``fixed``: a constant vision state per rig ``(R, 2)``."""

    coos: Coos
    states: np.ndarray
    name: str = "fixed"
    score: bool = True

    def __post_init__(self) -> None:
        states = as_finite("fixed.states", self.states, (len(self.coos.rigs), 2))
        for r, rig in enumerate(self.coos.rigs):
            rig.check_states(states[r], f"fixed.states[{r}]")
        object.__setattr__(self, "states", states)

    @staticmethod
    def aimed_at(coos: Coos, point: np.ndarray, score: bool = True) -> FixedPolicy:
        """Every rig aimed at one world point (e.g. the centre of the arm's working volume)."""
        states = np.stack([rig.aim(as_finite("fixed.point", point, (3,))) for rig in coos.rigs])
        return FixedPolicy(coos, states, score=score)

    def plan(self, inp: PlanningInput) -> VisionPlan:
        n = self.coos.params.steps
        return _scored(self.coos, inp, np.repeat(self.states[:, None, :], n + 1, axis=1), self.score)


@dataclass(frozen=True)
class TcpPolicy:
    """Baseline ``tcp``: each camera tracks the end effector along the arm's planned path (servo-limited)."""

    coos: Coos
    name: str = "tcp"
    score: bool = True

    def plan(self, inp: PlanningInput) -> VisionPlan:
        p = self.coos.params
        states = np.stack(
            [
                servo_follow(inp.vision_states[r], rig.aim(inp.tcp[1:])[None], p.dt, p.servo, rig.lower, rig.upper)[0]
                for r, rig in enumerate(self.coos.rigs)
            ]
        )
        return _scored(self.coos, inp, states, self.score)


POLICY_NAMES = ("cease", "tcp", "fixed")


def working_volume_centre(arm_caps: np.ndarray) -> np.ndarray:
    """Centre of the arm's working volume along a trajectory: the mean of its capsules' axis end points."""
    caps = as_finite("arm_caps", arm_caps)
    return caps[..., 0:6].reshape(-1, 3).mean(axis=0)


def make_policy(name: str, coos: Coos, fixed_point: np.ndarray | None = None, score: bool = True) -> Policy:
    """The policy called ``name`` (one of :data:`POLICY_NAMES`); ``fixed`` needs ``fixed_point`` to aim at.
    ``score=False`` spares the baselines the COOS objective (a scheduler only needs their trajectories)."""
    if name == "cease":
        return CeasePolicy(coos)
    if name == "tcp":
        return TcpPolicy(coos, score=score)
    if name == "fixed":
        if fixed_point is None:
            raise ValueError("fixed_point: the fixed policy needs a point to aim at")
        return FixedPolicy.aimed_at(coos, fixed_point, score=score)
    raise ValueError(f"policy: unknown name {name!r}; expected one of {', '.join(POLICY_NAMES)}")

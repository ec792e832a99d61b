"""What COOS plans with: its parameters (defaults: DESIGN.md §9), its input, the per-cycle scene and its plan."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .candidates import ServoLimits
from .checks import check_positive
from .lookout import LookoutParams
from .safe_region import PotentialParams, SafeRegionUpdate
from .sce import SCEs


@dataclass(frozen=True)
class CoosParams:
    """COOS parameters (defaults: DESIGN.md §9)."""

    horizon: float = 1.0
    steps: int = 10
    gamma: float = 0.9
    alpha: float = 0.9
    smooth_sigma: float = 0.35
    a_max: float = 5.0
    r_p: float = 0.1
    r_o: float = 0.5
    meas_sigma: float = 0.03
    margin: float = 0.05
    eps: float = 1e-6
    d_max: float = 3.0
    rounds: int = 3
    p_detect: float = 1.0  # chance a look finds a part in view (the detector's; 1: the paper's perfect detector)
    revisit_tau: float = 0.0  # s: revisit weight exp(−t_reach/τ) of parts out of reach in the horizon (0: off)
    rest_bias: float = 0.0  # per rad: J's preference for looking at the planner's rest point where risk ties (0: off)
    potentials: PotentialParams = field(default_factory=PotentialParams)
    lookout: LookoutParams = field(default_factory=LookoutParams)  # where people come from (0 weight: off)
    servo: ServoLimits = field(default_factory=ServoLimits)

    def __post_init__(self) -> None:
        for name in ("horizon", "smooth_sigma", "a_max", "r_p", "r_o", "meas_sigma", "eps", "d_max"):
            check_positive(f"coos.{name}", getattr(self, name))
        if self.steps < 1 or self.rounds < 1:
            raise ValueError(f"coos.steps/rounds: must be ≥ 1, got {self.steps}, {self.rounds}")
        if not 0.0 < self.p_detect <= 1.0 or self.revisit_tau < 0.0 or self.rest_bias < 0.0:
            raise ValueError(
                f"coos.p_detect in (0, 1], revisit_tau and rest_bias ≥ 0: got {self.p_detect}, {self.revisit_tau}, "
                f"{self.rest_bias}"
            )
        for name in ("gamma", "alpha"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"coos.{name}: must be in (0, 1], got {getattr(self, name)}")

    @property
    def dt(self) -> float:
        return self.horizon / self.steps


@dataclass(frozen=True)
class PlanningInput:
    """What a policy plans from: current vision states ``(R, 2)``, the arm's capsules ``(n + 1, C, 7)`` and TCP
    ``(n + 1, 3)`` along its planned trajectory at ``t_j = j Δt``, the known SCEs and each rig's safe region."""

    vision_states: np.ndarray
    arm_caps: np.ndarray
    tcp: np.ndarray
    sces: SCEs
    safe_regions: tuple[SafeRegionUpdate, ...]
    lookout_ages: np.ndarray | None = None  # (M,) s since each lookout point was last in view (None: never)


@dataclass(frozen=True)
class VisionPlan:
    """A vision-state trajectory per rig ``(R, n + 1, 2)`` at ``times``, its objective and CPE per interval."""

    times: np.ndarray
    states: np.ndarray
    objective: float
    cpe: np.ndarray
    candidates: int
    potentials: int


@dataclass(frozen=True)
class Scene:
    """Everything about one planning cycle that no candidate changes (computed once per cycle)."""

    sces: SCEs
    x: np.ndarray  # (n, K, 3) nominal positions at t_1..t_n
    l_nominal: np.ndarray  # (n, K)
    l_worst: np.ndarray  # (n, K)
    occluded: np.ndarray  # (R, n, K)
    lam_x: np.ndarray  # (K,)
    lam_v: np.ndarray  # (K,)
    p_orient: np.ndarray  # (2, K): orientation certainty factor if unobserved / observed
    reach: np.ndarray  # (K,): revisit weight (cpe.revisit_weight), 0 for potential SCEs
    lookout_x: np.ndarray  # (n, M, 3): the lookout points at every step
    lookout_occluded: np.ndarray  # (R, n, M): hidden from rig r by the arm at step j + 1
    lookout_ages: np.ndarray  # (M,)
    lookout_weights: np.ndarray  # (M,)

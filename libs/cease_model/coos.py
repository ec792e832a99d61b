"""COOS search (paper §IV-D, Alg. 1 with DESIGN.md §8): the best pair of vision trajectories over the horizon.

``J = Σ_j γʲ ln(1 − p̂_c^j) + αʲ ln p(s^j | s^{j−1})`` over candidate trajectories of both rigs. Known and potential
SCEs are rolled out with the OUE law under each candidate's observations; an SCE is validly observed when either
camera sees it (frustum and no occlusion by the arm). Both rigs are chosen jointly by coordinate ascent on J.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .candidates import ServoLimits, aim_points, candidate_targets, servo_follow
from .checks import as_finite, check_positive
from .cpe import collision_criterion, combine_cpe, log_survival, poe, worst_case_criterion
from .geometry import angle_between
from .oue import invalid_observation_covariance, variance_bound_step
from .rig import RigGeometry, ray_occluded
from .safe_region import PotentialParams, SafeRegionGrid, SafeRegionUpdate, spawn_potentials
from .sce import COV_O, COV_V, COV_X, SCEs, ball_probability_bound, chi2_3_cdf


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
    potentials: PotentialParams = field(default_factory=PotentialParams)
    servo: ServoLimits = field(default_factory=ServoLimits)

    def __post_init__(self) -> None:
        for name in ("horizon", "smooth_sigma", "a_max", "r_p", "r_o", "meas_sigma", "eps", "d_max"):
            check_positive(f"coos.{name}", getattr(self, name))
        if self.steps < 1 or self.rounds < 1:
            raise ValueError(f"coos.steps/rounds: must be ≥ 1, got {self.steps}, {self.rounds}")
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


class Coos:
    """The COOS planner for a set of rigs (their geometry and safe-region grids)."""

    def __init__(self, rigs: tuple[RigGeometry, ...], grids: tuple[SafeRegionGrid, ...], params: CoosParams) -> None:
        if len(rigs) != len(grids) or not rigs:
            raise ValueError(f"rigs/grids: need one grid per rig, got {len(rigs)} rigs and {len(grids)} grids")
        self.rigs, self.grids, self.params = rigs, grids, params

    # -- per-cycle precomputation -------------------------------------------------------------------------------
    def check_input(self, inp: PlanningInput) -> None:
        n = self.params.steps
        as_finite("arm_caps", inp.arm_caps, (n + 1, None, 7))
        as_finite("tcp", inp.tcp, (n + 1, 3))
        states = as_finite("vision_states", inp.vision_states, (len(self.rigs), 2))
        for r, rig in enumerate(self.rigs):
            rig.check_states(states[r], f"vision_states[{r}]")
        if len(inp.safe_regions) != len(self.rigs):
            raise ValueError(f"safe_regions: expected {len(self.rigs)}, got {len(inp.safe_regions)}")

    def scene(self, inp: PlanningInput) -> Scene:
        """Spawn potential SCEs, predict every SCE over the horizon and test it against the arm (``l``, ``l′``)."""
        self.check_input(inp)
        p = self.params
        pots = [
            spawn_potentials(g, sr, inp.arm_caps, p.horizon, p.d_max, p.potentials)[0]
            for g, sr in zip(self.grids, inp.safe_regions, strict=True)
        ]
        sces = SCEs.concat(inp.sces, *pots)
        t = p.dt * np.arange(p.steps + 1)
        path = sces.x[None] + t[:, None, None] * sces.v[None]
        x, caps = path[1:], inp.arm_caps[1:, None]
        l_nom = collision_criterion(x, sces.radius, caps, p.margin, x_prev=path[:-1])
        l_worst = worst_case_criterion(
            sces.x[None], sces.v[None], t[1:, None], p.a_max, sces.radius, caps, p.margin, t_prev=t[:-1, None]
        )
        occluded = np.stack([ray_occluded(np.broadcast_to(rig.position, x.shape), x, caps) for rig in self.rigs])
        lam_x = np.linalg.eigvalsh(sces.cov[:, COV_X])[:, -1]
        lam_v = np.linalg.eigvalsh(sces.cov[:, COV_V])[:, -1]
        _, so_unobserved = invalid_observation_covariance(sces.cov, p.dt)
        p_orient = np.stack(
            [ball_probability_bound(p.r_o, so_unobserved), ball_probability_bound(p.r_o, sces.cov[:, COV_O])]
        )
        return Scene(sces, x, l_nom, l_worst, occluded, lam_x, lam_v, p_orient)

    # -- candidates ---------------------------------------------------------------------------------------------
    def candidates(self, inp: PlanningInput, scene: Scene) -> list[np.ndarray]:
        """Candidate trajectories ``(B_r, n + 1, 2)`` per rig (:mod:`cease_model.candidates`)."""
        p = self.params
        known = ~scene.sces.potential
        pot_x = scene.sces.x[scene.sces.potential]
        points, _ = aim_points(inp.tcp, scene.sces.x[known], scene.sces.v[known], pot_x, p.horizon)
        tracks = np.concatenate([inp.tcp[None, 1:], np.swapaxes(scene.x[:, known], 0, 1)])
        targets = [
            candidate_targets(rig, inp.vision_states[r], points, tracks, p.steps) for r, rig in enumerate(self.rigs)
        ]
        rows = np.repeat(np.arange(len(self.rigs)), [len(t) for t in targets])  # all rigs in one batch
        lower = np.stack([rig.lower for rig in self.rigs])[rows]
        upper = np.stack([rig.upper for rig in self.rigs])[rows]
        trajs = servo_follow(inp.vision_states[rows], np.concatenate(targets), p.dt, p.servo, lower, upper)
        return np.split(trajs, np.cumsum([len(t) for t in targets])[:-1])

    def visibility(self, r: int, trajs: np.ndarray, scene: Scene) -> np.ndarray:
        """``V[c, j, k]``: rig ``r`` on candidate ``c`` sees SCE ``k`` at step ``j + 1`` (frustum, not occluded)."""
        return self.rigs[r].in_frustum(trajs[:, 1:], scene.x[None]) & ~scene.occluded[r][None]

    # -- objective ----------------------------------------------------------------------------------------------
    def smoothness(self, r: int, trajs: np.ndarray) -> np.ndarray:
        """``Σ_j αʲ ln p(s^j | s^{j−1})`` per candidate: ``−θ²/(2σ²)`` with θ the arc between consecutive optical
        axes (DESIGN.md §8.5); ``−inf`` for a step beyond the servo speed limit."""
        p = self.params
        d = self.rigs[r].direction(trajs)
        theta = angle_between(d[:, 1:], d[:, :-1])
        weights = p.alpha ** np.arange(1, p.steps + 1)
        ln_p = -(theta**2) / (2 * p.smooth_sigma**2)
        too_fast = np.any(np.abs(np.diff(trajs, axis=1)) > p.servo.speed * p.dt * (1 + 1e-6), axis=-1)
        return np.where(too_fast.any(axis=1), -np.inf, ln_p @ weights)

    def risk(self, observed: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """``Σ_j γʲ ln(1 − p̂_c^j)`` per candidate and the combined CPE ``(B, n)`` for observations ``(B, n, K)``.

        Known SCEs: OUE rollout of the variance bounds, certainty, eq. PoE. Potential SCEs: certainty 0, removed
        once observed (DESIGN.md §8.8). ``ln(1 − p̂_c) = Σ_k ln(1 − p̂_k)`` (independence, §8.4) with each ``p̂_k``
        clipped below ``1 − ε``, so clearing one of several certain threats still counts.
        """
        p = self.params
        pot = scene.sces.potential
        b, n, _ = observed.shape
        known = ~pot
        obs_known = observed[..., known]
        lam_x = np.broadcast_to(scene.lam_x[known], (b, int(known.sum())))
        lam_v = np.broadcast_to(scene.lam_v[known], lam_x.shape)
        lam_steps = np.empty(obs_known.shape)
        for j in range(n):
            lam_x, lam_v = variance_bound_step(lam_x, lam_v, p.dt, obs_known[:, j], p.a_max, p.meas_sigma**2)
            lam_steps[:, j] = lam_x
        u = chi2_3_cdf(p.r_p**2 / lam_steps) * np.where(obs_known, scene.p_orient[1, known], scene.p_orient[0, known])
        probs = np.empty(observed.shape)
        probs[..., known] = poe(scene.l_nominal[:, known], scene.l_worst[:, known], obs_known, u)
        seen_pot = np.logical_or.accumulate(observed[..., pot], axis=1)
        probs[..., pot] = (1.0 - seen_pot) * poe(scene.l_nominal[:, pot], scene.l_worst[:, pot], 0.0, 0.0)
        ln_surv = log_survival(probs, p.eps).sum(axis=-1)
        return ln_surv @ (p.gamma ** np.arange(1, n + 1)), combine_cpe(probs, axis=-1)

    # -- search -------------------------------------------------------------------------------------------------
    def plan(self, inp: PlanningInput) -> VisionPlan:
        """Alg. 1: evaluate candidates and keep the best (``bestJ`` starts at −∞, DESIGN.md §8.1)."""
        scene = self.scene(inp)
        trajs = self.candidates(inp, scene)
        return self.search(trajs, scene)

    def search(self, trajs: list[np.ndarray], scene: Scene) -> VisionPlan:
        """Coordinate ascent over the rigs' candidate sets: each round re-picks every rig's best candidate given the
        others' current picks (start: each rig's first candidate). Monotone in J; stops when no pick changes."""
        vis = [self.visibility(r, t, scene) for r, t in enumerate(trajs)]
        smooth = [self.smoothness(r, t) for r, t in enumerate(trajs)]
        rigs = range(len(trajs))
        choice = [0] * len(trajs)
        seen_with: list[list[int] | None] = [None] * len(trajs)  # the others' picks at a rig's last evaluation
        evaluated = 0
        best_j, best_cpe = -np.inf, np.zeros(self.params.steps)  # Alg. 1's bestJ, from −∞ (DESIGN.md §8.1)
        for _ in range(self.params.rounds):
            changed = False
            for r in rigs:
                others = [choice[o] for o in rigs if o != r]
                if others == seen_with[r]:
                    continue
                seen_with[r] = others
                observed = vis[r].copy()
                for o in rigs:
                    if o != r:
                        observed |= vis[o][choice[o]]
                risk, cpe = self.risk(observed, scene)
                total = risk + smooth[r] + sum(smooth[o][choice[o]] for o in rigs if o != r)
                evaluated += len(total)
                pick = choice[r] if total[choice[r]] >= total.max() else int(np.argmax(total))
                changed |= pick != choice[r]
                choice[r] = pick
                best_j, best_cpe = float(total[pick]), cpe[pick]
            if not changed:
                break
        states = np.stack([t[c] for t, c in zip(trajs, choice, strict=True)])
        times = self.params.dt * np.arange(self.params.steps + 1)
        n_pot = int(scene.sces.potential.sum())
        return VisionPlan(times, states, best_j, best_cpe, evaluated, n_pot)

    def evaluate(self, inp: PlanningInput, states: np.ndarray) -> VisionPlan:
        """Score a given plan ``(R, n + 1, 2)`` (e.g. a baseline's) with the same objective and CPE."""
        scene = self.scene(inp)
        trajs = [states[r][None] for r in range(len(self.rigs))]
        return self.search(trajs, scene)

"""COOS search (paper §IV-D, Alg. 1 with DESIGN.md §8): the best pair of vision trajectories over the horizon.

``J = Σ_j γʲ ln(1 − p̂_c^j) + αʲ ln p(s^j | s^{j−1})`` over candidate trajectories of both rigs. Known and potential
SCEs are rolled out with the OUE law under each candidate's observations; an SCE is validly observed when either
camera sees it (frustum and no occlusion by the arm). Both rigs are chosen jointly by coordinate ascent on J.
Issue 15: a look finds a part only with probability ``p_detect`` (the rollout takes the expectation,
:func:`~cease_model.oue.expected_variance_step`, eq. PoE with ``O = p_detect``), and a known SCE out of the arm's
reach within the horizon adds ``ln(1 − w (1 − O)(1 − u))`` to J with ``w`` its :meth:`Coos.revisit` weight (not to
the CPE), so every tracked part is revisited; ``p_detect = 1``, ``revisit_tau = 0`` is the paper's objective.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .candidates import ServoLimits, aim_points, candidate_targets, servo_follow
from .checks import as_finite, check_positive
from .coos_kernels import frustum_visibility, risk_kernel, risk_memo, smoothness_kernel
from .cpe import collision_steps, reach_time, revisit_weight, worst_case_steps
from .geometry import angle_between, capsule_clearance, unit
from .oue import invalid_observation_covariance
from .rig import RigGeometry
from .safe_region import PotentialParams, SafeRegionGrid, SafeRegionUpdate, spawn_potentials
from .sce import COV_O, COV_V, COV_X, SCEs, chi2_3_cdf
from .scene_kernels import occluded_steps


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
    rest_tail: float = 0.0  # the rest term's final view held beyond the horizon: × Σ_{j>n} αʲ (0: the horizon only)
    potentials: PotentialParams = field(default_factory=PotentialParams)
    servo: ServoLimits = field(default_factory=ServoLimits)

    def __post_init__(self) -> None:
        for name in ("horizon", "smooth_sigma", "a_max", "r_p", "r_o", "meas_sigma", "eps", "d_max"):
            check_positive(f"coos.{name}", getattr(self, name))
        if self.steps < 1 or self.rounds < 1:
            raise ValueError(f"coos.steps/rounds: must be ≥ 1, got {self.steps}, {self.rounds}")
        tail = self.rest_tail > 0.0 and self.alpha == 1.0  # an endless sum
        if not 0.0 < self.p_detect <= 1.0 or min(self.revisit_tau, self.rest_bias, self.rest_tail) < 0.0 or tail:
            raise ValueError(
                f"coos.p_detect in (0, 1], revisit_tau, rest_bias, rest_tail ≥ 0 (rest_tail 0 with alpha 1): got "
                f"{self.p_detect}, {self.revisit_tau}, {self.rest_bias}, {self.rest_tail}"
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


class Coos:
    """The COOS planner for a set of rigs (their geometry and safe-region grids)."""

    def __init__(
        self,
        rigs: tuple[RigGeometry, ...],
        grids: tuple[SafeRegionGrid, ...],
        params: CoosParams,
        rest: np.ndarray | None = None,
    ) -> None:
        """``rest``: a world point to look at when nothing else lowers the risk (with ``rest_bias``; the cell's
        working-volume centre, the ``fixed`` baseline's aim)."""
        if len(rigs) != len(grids) or not rigs:
            raise ValueError(f"rigs/grids: need one grid per rig, got {len(rigs)} rigs and {len(grids)} grids")
        self.rigs, self.grids, self.params = rigs, grids, params
        self.rest = None if rest is None or params.rest_bias == 0.0 else as_finite("rest", rest, (3,))
        self.rest_axes = None if self.rest is None else [unit(self.rest - rig.position) for rig in rigs]
        self.rest_weights = params.alpha ** np.arange(1, params.steps + 1)  # αʲ, the last with the tail's Σ_{j>n} αʲ
        self.rest_weights[-1] += params.rest_tail * params.alpha ** (params.steps + 1) / (1 - params.alpha or 1.0)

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
        x, caps = path[1:], np.ascontiguousarray(inp.arm_caps[1:], dtype=float)
        # collision_criterion (swept), worst_case_criterion and ray_occluded, compiled for per-step capsule sets
        l_nom = collision_steps(path, sces.radius, caps, p.margin)
        l_worst = worst_case_steps(sces.x, sces.v, t, p.a_max, sces.radius, caps, p.margin)
        occluded = np.stack([occluded_steps(rig.position, x, caps) for rig in self.rigs])
        _, so_unobserved = invalid_observation_covariance(sces.cov, p.dt)
        # λ_max of Σ_x, Σ_v, and ball_probability_bound of Σ_o unobserved / observed, in one batch
        blocks = np.stack([sces.cov[:, COV_X], sces.cov[:, COV_V], so_unobserved, sces.cov[:, COV_O]])
        lam_x, lam_v, *lam_o = np.linalg.eigvalsh(blocks)[..., -1]
        p_orient = chi2_3_cdf(p.r_o**2 / np.stack(lam_o))
        return Scene(sces, x, l_nom, l_worst, occluded, lam_x, lam_v, p_orient, self.revisit(sces, caps))

    def revisit(self, sces: SCEs, caps: np.ndarray) -> np.ndarray:
        """Each known SCE's revisit weight: :func:`~cease_model.cpe.revisit_weight` of its soonest reach of the
        arm over the horizon (:func:`~cease_model.cpe.reach_time`, at its speed and ``a_max``)."""
        p = self.params
        if p.revisit_tau <= 0 or not len(sces):
            return np.zeros(len(sces))
        clear = capsule_clearance(sces.x[None], caps[:, None]).min(axis=0) - sces.radius - p.margin
        t = reach_time(clear, np.linalg.norm(sces.v, axis=-1), p.a_max)
        return np.where(sces.potential, 0.0, revisit_weight(t, p.revisit_tau))

    # -- candidates ---------------------------------------------------------------------------------------------
    def candidates(self, inp: PlanningInput, scene: Scene) -> list[np.ndarray]:
        """Candidate trajectories ``(B_r, n + 1, 2)`` per rig (:mod:`cease_model.candidates`)."""
        p = self.params
        known = ~scene.sces.potential
        pot_x = scene.sces.x[scene.sces.potential]
        points, _ = aim_points(inp.tcp, scene.sces.x[known], scene.sces.v[known], pot_x, p.horizon)
        if self.rest is not None:
            points = np.concatenate([points, self.rest[None]])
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
        rig = self.rigs[r]
        if not rig.level:
            return rig.in_frustum(trajs[:, 1:], scene.x[None]) & ~scene.occluded[r][None]
        tan_h, tan_v = float(np.tan(rig.fov_h / 2)), float(np.tan(rig.fov_v / 2))
        rel = scene.x - rig.position
        trajs = np.ascontiguousarray(trajs, dtype=float)
        camera = (rig.yaw, rig.camera_offset, rig.near, rig.far, tan_h, tan_v)
        return frustum_visibility(trajs, rel, scene.occluded[r], *camera)  # rig.in_frustum, compiled

    # -- objective ----------------------------------------------------------------------------------------------
    def rest_term(self, r: int, trajs: np.ndarray) -> np.ndarray:
        """``−rest_bias (Σ_j αʲ θ_j + rest_tail θ_n α^{n+1}/(1 − α))``, ``θ_j`` the angle (rad) from a candidate's
        optical axis at step ``j`` to the rest point: with equal risk, looking nearer a fixed install's view; the tail
        holds the final view past the horizon, so a turn back counts all the time it saves (else ≳ 1.3 rad stays)."""
        if self.rest_axes is None:
            return np.zeros(len(trajs))
        p = self.params
        theta = angle_between(self.rigs[r].direction(trajs[:, 1:]), self.rest_axes[r])
        return -p.rest_bias * theta @ self.rest_weights

    def smoothness(self, r: int, trajs: np.ndarray) -> np.ndarray:
        """``Σ_j αʲ ln p(s^j | s^{j−1})`` per candidate: ``−θ²/(2σ²)`` with θ the arc between consecutive optical
        axes (DESIGN.md §8.5); ``−inf`` for a step beyond the servo speed limit."""
        p = self.params
        trajs = np.ascontiguousarray(trajs, dtype=float)
        d = self.rigs[r].direction(trajs)
        weights = p.alpha ** np.arange(1, p.steps + 1)
        return smoothness_kernel(d, trajs, weights, p.smooth_sigma, p.servo.speed * p.dt * (1 + 1e-6))

    def risk(self, observed: np.ndarray, scene: Scene) -> tuple[np.ndarray, np.ndarray]:
        """``Σ_j γʲ ln(1 − p̂_c^j)`` per candidate and the combined CPE ``(B, n)`` for observations ``(B, n, K)``.

        Known SCEs: OUE rollout of the variance bounds in expectation over the detector (``p_detect``), certainty,
        eq. PoE with ``O = p_detect`` where seen, and the revisit term of those out of reach (J only). Potential
        SCEs: certainty 0, removed once observed (DESIGN.md §8.8). ``ln(1 − p̂_c) = Σ_k ln(1 − p̂_k)``
        (independence, §8.4) with each ``p̂_k`` clipped below ``1 − ε``, so clearing one of several certain threats
        still counts. Compiled (:func:`~cease_model.coos_kernels.risk_kernel`: oue.expected_variance_step,
        sce.chi2_3_cdf, cpe.poe, cpe.revisit_weight, cpe.log_survival and cpe.combine_cpe in one pass per
        candidate).
        """
        observed = np.ascontiguousarray(observed, dtype=bool)
        return self._risk(observed, np.zeros(observed.shape[1:], bool), scene, self._memo(scene))

    def _memo(self, scene: Scene) -> tuple[np.ndarray, ...]:
        return risk_memo(int((~scene.sces.potential).sum()), self.params.steps)

    def _risk(self, vis: np.ndarray, other: np.ndarray, scene: Scene, memo: tuple) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`risk` for observations ``vis (B, n, K) | other (n, K)`` (compiled, one pass per candidate; ``memo``
        shares known SCEs' terms between the calls of one cycle)."""
        p = self.params
        gamma = p.gamma ** np.arange(1, p.steps + 1)
        args = (scene.sces.potential, scene.lam_x, scene.lam_v, scene.p_orient, scene.l_nominal, scene.l_worst)
        const = (p.p_detect, p.dt, p.a_max, p.meas_sigma**2, p.r_p**2, p.eps, gamma, memo)
        return risk_kernel(vis, other, *args, scene.reach, *const)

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
        smooth = [self.smoothness(r, t) + self.rest_term(r, t) for r, t in enumerate(trajs)]
        memo = self._memo(scene)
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
                other = np.zeros(vis[r].shape[1:], bool)
                for o in rigs:
                    if o != r:
                        other |= vis[o][choice[o]]
                risk, cpe = self._risk(vis[r], other, scene, memo)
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

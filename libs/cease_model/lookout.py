"""Lookout points: where people come from, and how long since a camera last looked there (issue 15, beyond the
paper).

COOS's objective is the risk to the arm within its 1 s horizon; a person walking in from 2–3 m away, or standing
beside the table, is no risk yet and nothing draws a camera to them — they are found late, when they are already
close. Lookout points sample the floor around the arm (rings about its base at a person's chest height, outside the
cell's boxes); each has an age, the time since some camera had it in view, not hidden by the arm. J gains
``−κ Σ_j γʲ mean_i w_i s_ij``: ``s_ij = 1 − exp(−a_ij/τ)`` the staleness of point ``i`` at step ``j`` of a plan
(its age reset where the plan sees it), ``w_i`` its revisit weight (:func:`~cease_model.cpe.revisit_weight` of how
soon someone standing there could reach the arm). ``κ = 0`` is the paper's objective.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .checks import as_finite, check_positive
from .cpe import reach_time, revisit_weight
from .geometry import capsule_clearance

NEVER = 1e9  # s: the age of a point never in view (its staleness is 1)


@dataclass(frozen=True)
class LookoutParams:
    """The lookout term's weight ``κ`` (0: off) and staleness time ``τ`` (s); the points' rings about the arm's base
    (``inner`` to ``outer`` m every ``ring_step`` m, a point every ``azimuth_step_deg``) at ``height`` m above the
    base's plane, at most ``aims`` of the stalest among the aim points."""

    weight: float = 0.0
    tau: float = 2.0
    inner: float = 1.0
    outer: float = 2.5
    ring_step: float = 0.5
    azimuth_step_deg: float = 20.0
    height: float = 0.3
    aims: int = 3

    def __post_init__(self) -> None:
        for name in ("tau", "inner", "ring_step", "azimuth_step_deg"):
            check_positive(f"lookout.{name}", getattr(self, name))
        if self.weight < 0 or self.outer < self.inner or self.aims < 0:
            raise ValueError(
                f"lookout.weight, aims ≥ 0 and outer ≥ inner: got {self.weight}, {self.aims}, {self.outer} < "
                f"{self.inner}"
            )


def lookout_points(params: LookoutParams, boxes: np.ndarray) -> np.ndarray:
    """The lookout points ``(M, 3)``: the rings of ``params`` about the origin (the arm's base) without the points
    whose floor position lies inside a box's footprint (``boxes (N, 6)``: min xyz, max xyz; nobody stands on a
    table)."""
    radii = np.arange(params.inner, params.outer + 1e-9, params.ring_step)
    azimuth = np.deg2rad(np.arange(0.0, 360.0 - 1e-9, params.azimuth_step_deg))
    r, a = (g.ravel() for g in np.meshgrid(radii, azimuth, indexing="ij"))
    points = np.stack([r * np.cos(a), r * np.sin(a), np.full(len(r), params.height)], axis=-1)
    boxes = as_finite("boxes", boxes, (None, 6))
    inside = (
        (points[:, None, 0] >= boxes[None, :, 0])
        & (points[:, None, 0] <= boxes[None, :, 3])
        & (points[:, None, 1] >= boxes[None, :, 1])
        & (points[:, None, 1] <= boxes[None, :, 4])
    ).any(axis=1)
    return points[~inside]


def lookout_weights(points: np.ndarray, arm_caps: np.ndarray, a_max: float, margin: float, tau: float) -> np.ndarray:
    """Each point's weight ``w_i``: :func:`~cease_model.cpe.revisit_weight` of the soonest time someone standing
    there (speed 0, accelerating at ``a_max``) reaches the arm over the horizon (``arm_caps (n, C, 7)``); 1 with
    ``tau`` 0 (every point alike)."""
    if tau <= 0:
        return np.ones(len(points))
    clear = capsule_clearance(points[None], arm_caps[:, None]).min(axis=0) - margin
    return revisit_weight(reach_time(clear, np.zeros(len(points)), a_max), tau)


def advance_ages(ages: np.ndarray, seen: np.ndarray, elapsed: float) -> np.ndarray:
    """The points' ages after ``elapsed`` s: 0 where ``seen`` now, older by ``elapsed`` elsewhere (at most
    :data:`NEVER`)."""
    return np.where(seen, 0.0, np.minimum(np.asarray(ages, float) + max(elapsed, 0.0), NEVER))


def plan_staleness(seen: np.ndarray, ages: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """Staleness ``s_ij = 1 − exp(−a_ij/τ)`` ``(B, n, M)`` along plans that see point ``i`` at step ``j`` where
    ``seen (B, n, M)``: the age ``a_ij`` is the time since the plan's last look at it, or its age now
    (``ages (M,)``, :data:`NEVER` for never) plus ``j Δt`` before the plan's first."""
    n = seen.shape[1]
    step = np.arange(1, n + 1)[None, :, None]
    last = np.maximum.accumulate(np.where(seen, step, 0), axis=1)
    age = np.where(last > 0, (step - last) * dt, np.asarray(ages, float)[None, None, :] + step * dt)
    return -np.expm1(-age / tau)


@numba.njit(cache=True)
def _stale_kernel(seen, fresh, weights, decay, discount, out):  # pragma: no cover - compiled
    """``Σ_i w_i Σ_j γʲ s_ij`` per plan with ``1 − s = exp(−a/τ)`` carried step to step: 1 where seen, else times
    ``decay = exp(−Δt/τ)`` (no exponential in the loop)."""
    b, n, m = seen.shape
    for c in range(b):
        total = 0.0
        for i in range(m):
            e, acc = fresh[i], 0.0
            for j in range(n):
                e = 1.0 if seen[c, j, i] else e * decay
                acc += discount[j] * (1.0 - e)
            total += weights[i] * acc
        out[c] = total


def lookout_term(
    seen: np.ndarray, ages: np.ndarray, weights: np.ndarray, dt: float, gamma: float, params: LookoutParams
) -> np.ndarray:
    """``−κ Σ_j γʲ mean_i w_i s_ij`` per plan ``(B,)`` (the module docstring; :func:`plan_staleness`, compiled)."""
    b, n, m = seen.shape
    out = np.zeros(b)
    if m and params.weight > 0:
        fresh = np.exp(-np.asarray(ages, float) / params.tau)
        discount = gamma ** np.arange(1, n + 1)
        decay = float(np.exp(-dt / params.tau))
        _stale_kernel(np.ascontiguousarray(seen, dtype=bool), fresh, np.asarray(weights, float), decay, discount, out)
    return -params.weight / max(m, 1) * out

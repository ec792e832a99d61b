"""Collision probability estimate (paper §IV-D, eq. PoE) and its combination over SCEs (DESIGN.md §8.2, §8.4)."""

from __future__ import annotations

import numpy as np

from .geometry import capsule_clearance, unit
from .scene_kernels import rest_hits, swept_hits

_V_EPS = 1e-9


def collision_criterion(
    x: np.ndarray, radius: np.ndarray, caps: np.ndarray, margin: float = 0.0, x_prev: np.ndarray | None = None
) -> np.ndarray:
    """``l(s_e, q)``: 1 where an SCE envelope (sphere of ``radius`` at ``x``) touches an arm capsule at ``q``.

    With ``x_prev`` the envelope is swept from ``x_prev`` to ``x`` (the interval ``[t_{i−1}, t_i]``), so an SCE that
    passes through a link between two samples still counts; the sweep is bounded by the sphere at the midpoint
    grown by half the displacement (conservative, and as cheap as a point test). ``x``: ``(..., 3)``,
    ``radius``: ``(...)``, ``caps``: ``(..., C, 7)`` broadcast against ``x[..., None, :]``.
    """
    radius = np.asarray(radius)
    if x_prev is not None:
        radius = radius + 0.5 * np.linalg.norm(x - x_prev, axis=-1)
        x = 0.5 * (x + x_prev)
    return capsule_clearance(x, caps) < radius + margin


def worst_case_position(x: np.ndarray, v: np.ndarray, t: np.ndarray, a_max: float) -> np.ndarray:
    """DESIGN.md §8.2 (replacing the paper's ``v′``): the position after accelerating at ``a_max`` along the
    velocity from the start of planning, ``x + v t + ½ a_max t² v̂``. Equals ``x + v t`` when ``a_max = 0``."""
    t = np.asarray(t)[..., None]
    return x + v * t + 0.5 * a_max * t**2 * unit(v)


def worst_case_criterion(
    x: np.ndarray,
    v: np.ndarray,
    t: np.ndarray,
    a_max: float,
    radius: np.ndarray,
    caps: np.ndarray,
    margin: float = 0.0,
    t_prev: np.ndarray | None = None,
) -> np.ndarray:
    """``l(v′)``: the collision criterion along the worst-case path (:func:`worst_case_position`), swept over
    ``[t_prev, t]`` when ``t_prev`` is given.

    For an SCE at rest the worst direction is straight at the arm: the clearance shrinks by ``½ a_max t²``.
    ``x``, ``v`` are the state at the start of planning; ``t`` the time since then.
    """
    t = np.asarray(t)
    moving = np.linalg.norm(v, axis=-1) > _V_EPS
    prev = None if t_prev is None else worst_case_position(x, v, t_prev, a_max)
    hit_moving = collision_criterion(worst_case_position(x, v, t, a_max), radius, caps, margin, prev)
    clearance_rest = capsule_clearance(x + v * t[..., None], caps) - 0.5 * a_max * t**2
    return np.where(moving, hit_moving, clearance_rest < np.asarray(radius) + margin)


def collision_steps(path: np.ndarray, radius: np.ndarray, caps: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """:func:`collision_criterion` swept over each interval of ``path (n + 1, K, 3)`` against that interval's end
    capsules ``caps (n, C, 7)`` → ``(n, K)`` (compiled; COOS's per-cycle scene)."""
    path = np.ascontiguousarray(path, dtype=float)
    return swept_hits(path[1:], path[:-1], np.asarray(radius, dtype=float), caps, margin)


def worst_case_steps(
    x: np.ndarray, v: np.ndarray, t: np.ndarray, a_max: float, radius: np.ndarray, caps: np.ndarray, margin: float = 0.0
) -> np.ndarray:
    """:func:`worst_case_criterion` of SCEs ``x``, ``v`` ``(K, 3)`` over each interval ``[t_{j−1}, t_j]`` of the times
    ``t (n + 1,)`` against that interval's end capsules ``caps (n, C, 7)`` → ``(n, K)`` (compiled)."""
    t = np.asarray(t, dtype=float)
    radius = np.asarray(radius, dtype=float)
    path = worst_case_position(x[None], v[None], t[:, None], a_max)
    moving = np.linalg.norm(v, axis=-1) > _V_EPS
    hit_moving = swept_hits(path[1:], path[:-1], radius, caps, margin)
    if moving.all():
        return hit_moving
    return np.where(moving, hit_moving, rest_hits(x, v, t[1:], a_max, radius, caps, margin))


def poe(l_nominal: np.ndarray, l_worst: np.ndarray, observed: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Paper eq. (PoE), the CPE of one SCE over one interval:

    ``p̂ = (1 − l(v)) l(v′) (O − 1)(u − 1) + l(v) (1 − O u)``.
    Nominal collision: 1 unobserved, ``1 − u`` observed. Only the worst case collides: ``1 − u`` unobserved, 0
    observed. No collision either way: 0. (The paper's prose says ``1 − u`` for the worst case regardless of O; the
    equation, implemented here, gives 0 when observed.)
    """
    l_n = np.asarray(l_nominal, dtype=float)
    l_w = np.asarray(l_worst, dtype=float)
    o = np.asarray(observed, dtype=float)
    u = np.asarray(u, dtype=float)
    return (1.0 - l_n) * l_w * (o - 1.0) * (u - 1.0) + l_n * (1.0 - o * u)


def combine_cpe(p: np.ndarray, axis: int = -1) -> np.ndarray:
    """DESIGN.md §8.4: independent SCEs, ``1 − p̂_c = Π_k (1 − p̂_ck)`` over ``axis``."""
    return 1.0 - np.prod(1.0 - np.asarray(p), axis=axis)


def log_survival(p: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """``ln(1 − p̂)`` with ``p̂`` clipped below ``1 − ε`` (DESIGN.md §8.4), so a certain collision costs ``ln ε``."""
    return np.log1p(-np.clip(p, 0.0, 1.0 - eps))


def reach_time(clearance: np.ndarray, speed: np.ndarray, a_max: float) -> np.ndarray:
    """Soonest time (s) an SCE ``clearance`` m from the arm, moving at ``speed`` m/s toward it and accelerating at
    ``a_max``, can touch it: the root of ``speed·t + a_max t²/2 = clearance`` (0 when already touching)."""
    d, v = np.maximum(np.asarray(clearance, float), 0.0), np.asarray(speed, float)
    return 2 * d / np.maximum(v + np.sqrt(v**2 + 2 * a_max * d), 1e-12)


def revisit_weight(t_reach: np.ndarray, tau: float) -> np.ndarray:
    """The weight ``exp(−t_reach/τ)`` of an SCE that reaches no link within the horizon in J (DESIGN.md §8 beyond,
    issue 15): it enters as ``p̂ = w (1 − O)(1 − u)`` (eq. PoE's worst-case branch, weighted), so COOS revisits
    every tracked part the sooner the closer it can get to the arm; ``τ = 0`` turns it off (weight 0)."""
    return np.exp(-np.asarray(t_reach, float) / tau) if tau > 0 else np.zeros(np.shape(t_reach))

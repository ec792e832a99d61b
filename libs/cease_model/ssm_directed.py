"""The directed form of speed and separation monitoring (:mod:`.ssm`'s module docstring, ISO/TS 15066 eq. 1 per
tracked part): each envelope's clearance and the part's and the arm's closing speeds, the speed scale that keeps
every separation protective, and what limits it — which envelope, and how much of the limit is its standard
deviations (what the arm driver reports as the reason the arm is slow)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .scene_kernels import directed_closing, segment_clearance, step_clearance
from .ssm import SsmParams, limb_pairs

LIMITS = ("part", "limb", "points", "unmonitored")  # what a row of directed_inputs is (envelope_rows)


def reach_distance(v0: np.ndarray | float, t: float, a_h: float, v_max: float) -> np.ndarray:
    """How far (m) a part moving toward the arm at ``v0`` may come in ``t``: speeding up at ``a_h`` to ``v_max``
    (at ``v0`` throughout when already faster) — the ``v_h (T_r + T_s)`` of eq. 1 for a monitored, accelerating part."""
    v0 = np.asarray(v0, float)
    t1 = np.clip((v_max - v0) / a_h, 0.0, t)
    return v0 * t + 0.5 * a_h * t1**2 + a_h * t1 * (t - t1)


def directed_speeds(
    seg: np.ndarray, vel: np.ndarray, caps: np.ndarray, caps_next: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per envelope segment ``(K, 2, 3)`` (a part's centre twice, or a limb's two ends): clearance of the segment to
    the arm's capsules ``(C, 7)``, its speed toward the arm (ends moving at ``vel``) and the arm's toward it
    (``caps`` → ``caps_next`` in ``dt``), both ≥ 0, as the rates at which each motion alone closes the clearance."""
    seg, vel = np.asarray(seg, float), np.asarray(vel, float)
    ends = np.stack([seg, seg + vel * dt, seg])  # now; the part moved; the arm moved — in one compiled call
    d, d_h, d_r = segment_clearance(ends, np.ascontiguousarray(np.stack([caps, caps, caps_next]), dtype=float))
    return d, _closing(d, d_h, dt), _closing(d, d_r, dt)


def arm_closing(points: np.ndarray, caps: np.ndarray, caps_next: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """:func:`directed_speeds` of still points ``(M, 3)`` without their own motion: clearance and the arm's speed
    toward each."""
    points = np.asarray(points, float).reshape(-1, 3)  # the point kernel: a zero-length segment's distances
    d, d_r = step_clearance(np.stack([points, points]), np.ascontiguousarray(np.stack([caps, caps_next]), dtype=float))
    return d, _closing(d, d_r, dt)


def _closing(d: np.ndarray, d_next: np.ndarray, dt: float) -> np.ndarray:
    return np.maximum((d - d_next) / dt, 0.0)


def directed_scales(
    d: np.ndarray, v_h: np.ndarray, v_r: np.ndarray, sigma_x: np.ndarray, sigma_v: np.ndarray, t_s: float, p: SsmParams
) -> np.ndarray:
    """Per part, the speed scale that keeps its separation ``d`` (clearance minus its envelope radius) protective,
    eq. 1 in the directed form with the arm's present stopping time ``t_s``: 0 where the part is closer than it may
    come while the arm stops (``S_h + C + Z``), else ``min(1, allowed v_r / v_r)``."""
    s_h = reach_distance(np.asarray(v_h) + p.k_sigma * np.asarray(sigma_v), p.t_r + t_s, p.a_h, p.v_max)
    room = np.asarray(d) - s_h - p.c - p.z - p.k_sigma * np.asarray(sigma_x)
    allowed = np.maximum(room, 0.0) / (p.t_r + 0.5 * t_s)
    scale = np.where(np.asarray(v_r) > 1e-9, allowed / np.maximum(v_r, 1e-9), 1.0)
    return np.where(room <= 0.0, 0.0, np.minimum(scale, 1.0))


def directed_scale(
    d: np.ndarray, v_h: np.ndarray, v_r: np.ndarray, sigma_x: np.ndarray, sigma_v: np.ndarray, t_s: float, p: SsmParams
) -> float:
    """The speed scale that keeps every part's separation protective: the smallest of :func:`directed_scales`
    (1 with no part)."""
    return float(np.min(directed_scales(d, v_h, v_r, sigma_x, sigma_v, t_s, p), initial=1.0))


def directed_inputs(
    envelopes: tuple[np.ndarray, ...],
    unmonitored: tuple[np.ndarray, np.ndarray],
    caps: np.ndarray,
    caps_next: np.ndarray,
    dt: float,
    t_s: float,
    p: SsmParams,
) -> tuple[np.ndarray, ...]:
    """Eq. 1's inputs ``(d, v_h, v_r, sigma_x, sigma_v)`` of :func:`directed_scales`, one row per envelope ``(seg,
    vel, radius, sigma_x, sigma_v)`` then per ``unmonitored`` sphere ``(centres, radii)`` of
    :meth:`~.ssm.CloudEnvelopes.at` — those coming at ``v_unknown`` whatever they did, so only their clearance and the
    arm's speed toward them are computed —, the arm moving ``caps`` → ``caps_next`` in ``dt`` and stopping in
    ``t_s``."""
    seg, vel, radius, sigma_x, sigma_v = envelopes
    reach = (p.k_sigma, p.t_r + t_s, p.a_h, p.v_max, p.c + p.z, p.t_r + 0.5 * t_s)
    f = np.ascontiguousarray
    d, v_h, v_r = directed_closing(f(seg), f(vel), radius, sigma_x, sigma_v, f(caps), f(caps_next), dt, reach)
    centres, radii = unmonitored
    if not len(centres):  # no clouds: the SCEs alone
        return d - radius, v_h, v_r, sigma_x, sigma_v
    d_u, v_r_u = arm_closing(centres, caps, caps_next, dt)
    zero = np.zeros(len(centres))
    return (
        np.concatenate([d - radius, d_u - radii]),
        np.concatenate([v_h, np.full(len(centres), p.v_unknown)]),
        np.concatenate([v_r, v_r_u]),
        np.concatenate([sigma_x, zero]),
        np.concatenate([sigma_v, zero]),
    )


@dataclass(frozen=True)
class SsmLimit:
    """What holds the directed form's scale below 1 at one step: ``scale`` (:func:`directed_scale`), ``bare`` (the
    same stop's with every standard deviation 0: the rest is what the tracks' uncertainty costs), the limiting row of
    :func:`directed_inputs` (−1 when nothing limits) and its separation ``gap`` (m; inf when nothing limits)."""

    scale: float
    bare: float
    row: int
    gap: float


@dataclass(frozen=True)
class StopTime:
    """The arm's stopping time ``T_s`` as a function of the speed scale ``k`` it is given: ``onset`` plus the
    constant-deceleration brake of its fastest joint from ``k`` times the path's speed, ``max_j (base_j + k full_j)``
    — ``full`` the path's speed over the joint's acceleration limit (s), ``base`` what the arm's measured speed
    exceeds its command by, over the same (a real arm lags; 0 for one that follows exactly)."""

    onset: float
    base: np.ndarray
    full: np.ndarray

    def __call__(self, k: float) -> float:
        return self.onset + float(np.max(self.base + k * self.full, initial=0.0))


def consistent_scale(
    d: np.ndarray,
    v_h: np.ndarray,
    v_r: np.ndarray,
    sigma_x: np.ndarray,
    sigma_v: np.ndarray,
    t_s: StopTime,
    p: SsmParams,
    iterations: int = 10,
) -> tuple[float, int]:
    """The largest speed scale ``k`` in [0, 1] that eq. 1 allows with the stopping time of the arm moving at ``k``
    (``directed_scale(…, T_s(k)) ≥ k``), and the row that allows no more (the first to block above it; −1 at 1).
    The scale eq. 1 allows falls as ``T_s`` grows and ``T_s`` grows with ``k``, so ``k`` lies between the scales of
    the longest stop ``T_s(1)`` and the shortest ``T_s(0)``, and is found by bisection between them (to
    ``2^−iterations`` from below) on the rows whose scale at the longest stop is below the bracket's top (no other
    can stop it). With ``T_s`` from the present speed instead, a part within the arm's reach that it passes by flips
    the scale between 0 (stopping from the present speed takes too long) and 1 (from the slower speed that brings
    about, it does not): a limit cycle at the control rate. A row that gives no number (NaN) allows nothing."""
    unknown = np.isnan(np.stack([d, v_h, v_r, sigma_x, sigma_v])).any(axis=0)
    if unknown.any() or np.isnan(t_s(1.0)):
        return 0.0, int(np.argmax(unknown)) if unknown.any() else -1
    longest = directed_scales(d, v_h, v_r, sigma_x, sigma_v, t_s(1.0), p)
    if longest.min(initial=1.0) >= 1.0:
        return 1.0, -1
    rows = np.flatnonzero(longest < 1.0)
    inputs = [np.asarray(a)[rows] for a in (d, v_h, v_r, sigma_x, sigma_v)]
    shortest = directed_scales(*inputs, t_s(0.0), p)
    lo, hi = float(longest.min()), min(float(shortest.min()), 1.0)  # allowed; and above it nothing is
    if hi <= lo:
        return lo, int(rows[np.argmin(shortest)])
    keep = longest[rows] <= hi  # a row allowing more than hi at the longest stop allows every k ≤ hi
    rows, inputs, hi = rows[keep], [a[keep] for a in inputs], min(hi + 2.0**-iterations, 1.0)
    at_lo = at_hi = None  # the rows' scales at the bracket's ends, once evaluated there
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        at_mid = directed_scales(*inputs, t_s(mid), p)
        if at_mid.min() >= mid:
            lo, at_lo = mid, at_mid
        else:
            hi, at_hi = mid, at_mid
    at_lo = directed_scales(*inputs, t_s(lo), p) if at_lo is None else at_lo
    at_hi = directed_scales(*inputs, t_s(hi), p) if at_hi is None else at_hi
    return lo, int(rows[np.argmin(np.where(at_hi < hi, at_lo, np.inf))])  # of those blocking at hi, the nearest at lo


def directed_limit(
    d: np.ndarray,
    v_h: np.ndarray,
    v_r: np.ndarray,
    sigma_x: np.ndarray,
    sigma_v: np.ndarray,
    t_s: float | StopTime,
    p: SsmParams,
) -> SsmLimit:
    """:func:`directed_scale` of :func:`directed_inputs`' rows — with a :class:`StopTime`, :func:`consistent_scale`'s
    (the arm driver's) —, the row that sets it and the scale the same stop allows without the standard deviations."""
    if isinstance(t_s, StopTime):
        scale, row = consistent_scale(d, v_h, v_r, sigma_x, sigma_v, t_s, p)
        t_s = t_s(scale)
    else:
        scales = directed_scales(d, v_h, v_r, sigma_x, sigma_v, t_s, p)
        scale = float(np.min(scales, initial=1.0))
        row = int(np.argmin(scales)) if scale < 1.0 else -1
    zero = np.zeros(len(d))
    bare = float(np.min(directed_scales(d, v_h, v_r, zero, zero, t_s, p), initial=1.0))
    return SsmLimit(scale, bare, row, float(d[row]) if row >= 0 else float("inf"))


def envelope_rows(ids: np.ndarray, links: tuple[tuple[int, int], ...], owner: np.ndarray) -> tuple[np.ndarray, ...]:
    """What each row of :func:`directed_inputs` stands for — its kind (an index into :data:`LIMITS`) and its part ids
    ``(N, 2)`` (a limb's two; a part's id and −1; −1 twice for an unmonitored point) — for the SCEs ``ids``, the
    ``links`` of :func:`~.ssm.limb_envelopes` and the cloud points' ``owner`` rows of :func:`~.ssm.point_owners`:
    the SCEs, their limbs, the points a part owns and the unmonitored, as :func:`~.ssm.with_cloud_points` orders
    them."""
    ids, owner = np.asarray(ids, int), np.asarray(owner, int)
    parts = np.concatenate([np.stack([ids, np.full(len(ids), -1)], axis=1), ids[limb_pairs(ids, links)]])
    owned, n_free = parts[owner[owner >= 0]], int((owner < 0).sum())
    kinds = np.repeat(np.arange(len(LIMITS)), [len(ids), len(parts) - len(ids), len(owned), n_free])
    return kinds, np.concatenate([parts, owned, np.full((n_free, 2), -1)])

"""Compiled kernels of the COOS cycle (issue 16): the servo follower and aim selection of the candidates, and the
visibility, smoothness and risk of every candidate (the scene's are in :mod:`cease_model.scene_kernels`).

Each kernel is the loop form of a named numpy function and keeps its arithmetic in the same order, so the results
are the same to the last bit where only ``+ − × ÷ √`` are involved (the geometry, the servo follower) and to a few
ulps where numpy's vectorised transcendentals or its BLAS products differ from the scalar ones (frustum, arcs,
certainty, ``ln``); ``tests/test_coos_equivalence.py`` checks plans against the numpy implementation.
Compiled on first use and cached on disk (``cache=True``); :func:`warm_up` compiles them all.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_EPS = 1e-12  # geometry._EPS


@numba.njit(cache=True, inline="always")
def np_max(a, b):  # pragma: no cover - compiled
    """``np.maximum`` of two floats: a tie (±0) gives the second, NaN propagates."""
    return a if a > b or a != a else b


@numba.njit(cache=True, inline="always")
def np_min(a, b):  # pragma: no cover - compiled
    """``np.minimum`` of two floats: a tie (±0) gives the second, NaN propagates."""
    return a if a < b or a != a else b


@numba.njit(cache=True, inline="always")
def braking_speed_one(dist, dv, dt):  # pragma: no cover - compiled
    """candidates.braking_speed for one value, in its order of operations and numpy's tie rule."""
    d = np_max(dist, 0.0)
    m = np.floor(np.sqrt(0.25 + 2 * d / (dv * dt)) - 0.5)
    return np_min((d + dv * dt * m * (m + 1) / 2) / ((m + 1) * dt), (m + 1) * dv)


@numba.njit(cache=True)
def servo_follow_kernel(start, targets, dt, speed, accel, lower, upper):  # pragma: no cover - compiled
    """candidates.servo_follow: ``start``, ``lower``, ``upper`` ``(B, 2)``, ``targets`` ``(B, n, 2)``."""
    b, n = targets.shape[0], targets.shape[1]
    dv = accel * dt
    out = np.empty((b, n + 1, 2))
    for i in range(b):
        for a in range(2):
            lo, hi = lower[i, a], upper[i, a]
            pos, vel = start[i, a], 0.0
            out[i, 0, a] = pos
            for j in range(n):
                err = min(max(targets[i, j, a], lo), hi) - pos
                sign = 1.0 if err > 0 else (-1.0 if err < 0 else 0.0)
                want = sign * min(braking_speed_one(abs(err), dv, dt), speed)
                want = min(max(want, -braking_speed_one(pos - lo, dv, dt)), braking_speed_one(hi - pos, dv, dt))
                vel = vel + min(max(want - vel, -dv), dv)
                pos = min(max(pos + vel * dt, lo), hi)
                out[i, j + 1, a] = pos
    return out


@numba.njit(cache=True)
def greedy_distinct(close, max_aims):  # pragma: no cover - compiled
    """Indices kept by candidates.distinct_aims: in order, each not ``close`` to one kept before, ≤ ``max_aims``."""
    keep = np.empty(min(close.shape[0], max_aims), np.int64)
    count = 0
    for i in range(close.shape[0]):
        if count == max_aims:
            break
        ok = True
        for m in range(count):
            if close[i, keep[m]]:
                ok = False
                break
        if ok:
            keep[count] = i
            count += 1
    return keep[:count]


@numba.njit(cache=True)
def frustum_visibility(trajs, rel, occluded, yaw, offset, near, far, tan_h, tan_v):  # pragma: no cover - compiled
    """Coos.visibility for a level rig: ``V[c, j, k]`` from states ``(B, n + 1, 2)``, points relative to the pivot
    ``(n, K, 3)`` and occlusion ``(n, K)`` (rig.in_frustum with ``R = Rz(yaw + θ1) Ry(θ2)``)."""
    b, n, k = trajs.shape[0], rel.shape[0], rel.shape[1]
    out = np.zeros((b, n, k), np.bool_)
    for c in range(b):
        for j in range(n):
            psi, tilt = yaw + trajs[c, j + 1, 0], trajs[c, j + 1, 1]
            cz, sz, cy, sy = np.cos(psi), np.sin(psi), np.cos(tilt), np.sin(tilt)
            r00, r01, r02 = cz * cy, -sz, cz * sy
            r10, r11, r12 = sz * cy, cz, sz * sy
            r20, r22 = -sy, cy
            for i in range(k):
                if occluded[j, i]:
                    continue
                px, py, pz = rel[j, i, 0], rel[j, i, 1], rel[j, i, 2]
                x = px * r00 + py * r10 + pz * r20 - offset[0]
                y = px * r01 + py * r11 - offset[1]
                z = px * r02 + py * r12 + pz * r22 - offset[2]
                out[c, j, i] = near <= x <= far and abs(y) <= x * tan_h and abs(z) <= x * tan_v
    return out


@numba.njit(cache=True, inline="always")
def _unit(x, y, z):  # pragma: no cover - compiled
    """geometry.unit for one vector."""
    norm = np.sqrt(x * x + y * y + z * z)
    if norm > _EPS:
        d = max(norm, _EPS)
        return x / d, y / d, z / d
    return 0.0, 0.0, 0.0


@numba.njit(cache=True)
def smoothness_kernel(dirs, trajs, weights, sigma, max_step):  # pragma: no cover - compiled
    """Coos.smoothness from the optical axes ``(B, n + 1, 3)`` of trajectories ``(B, n + 1, 2)``."""
    b, n = dirs.shape[0], dirs.shape[1] - 1
    out = np.empty(b)
    for c in range(b):
        total, feasible = 0.0, True
        for j in range(n):
            for a in range(2):
                if abs(trajs[c, j + 1, a] - trajs[c, j, a]) > max_step:
                    feasible = False
            ux, uy, uz = _unit(dirs[c, j + 1, 0], dirs[c, j + 1, 1], dirs[c, j + 1, 2])
            wx, wy, wz = _unit(dirs[c, j, 0], dirs[c, j, 1], dirs[c, j, 2])
            cx, cy, cz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
            theta = np.arctan2(np.sqrt(cx * cx + cy * cy + cz * cz), ux * wx + uy * wy + uz * wz)
            total += -(theta**2) / (2 * sigma**2) * weights[j]
        out[c] = total if feasible else -np.inf
    return out


@numba.njit(cache=True, inline="always")
def _chi2_3_cdf(x):  # pragma: no cover - compiled
    """sce.chi2_3_cdf for one value."""
    x = max(x, 0.0)
    return math.erf(np.sqrt(x / 2)) - np.sqrt(2 * x / np.pi) * np.exp(-x / 2)


@numba.njit(cache=True)
def risk_kernel(
    vis,
    other,
    potential,
    lam_x0,
    lam_v0,
    p_orient,
    l_nom,
    l_worst,
    reach,
    p_detect,
    dt,
    a_max,
    meas_var,
    r_p2,
    eps,
    gamma,
    memo,
):  # pragma: no cover - compiled
    """Coos.risk for observations ``vis (B, n, K) | other (n, K)``: per candidate ``Σ_j γʲ Σ_k ln(1 − p̂_k^j)`` and
    the combined CPE ``(B, n)``. Known SCEs: oue.expected_variance_step (oue.variance_bound_step when
    ``p_detect`` is 1), certainty sce.chi2_3_cdf × the orientation factor, cpe.poe with ``O = p_detect`` where
    seen (its expectation over the detector); potential SCEs: cpe.poe with certainty 0 until first observed, then 0;
    cpe.log_survival. ``reach (K,)``: cpe.revisit_weight of SCEs that touch no link in the horizon, their revisit
    term in J (not in the CPE).

    A known SCE's term at step ``j`` depends only on whether it was observed at steps ``1..j``: ``memo`` (see
    :func:`risk_memo`) keeps ``ln(1 − p̂)`` and ``1 − p̂`` per SCE and observation prefix (a node of the binary tree
    of prefixes), so candidates and rounds of one cycle that share a prefix share its certainty."""
    b, n, k = vis.shape
    filled, memo_log, memo_surv = memo
    use_memo = filled.shape[1] >= 2 ** (n + 1)
    risk = np.empty(b)
    cpe = np.empty((b, n))
    ln_surv, surv = np.empty(n), np.empty(n)
    grow_v = dt**2 * a_max**2
    ln_certain = np.log1p(-min(max(1.0, 0.0), 1.0 - eps))  # a potential SCE's threat: p̂ = poe(l, l′, 0, 0) = 1
    for c in range(b):
        ln_surv[:] = 0.0
        surv[:] = 1.0
        q = -1  # index among the known SCEs
        for i in range(k):
            if potential[i]:
                for j in range(n):
                    if vis[c, j, i] or other[j, i]:
                        break  # seen: removed (DESIGN.md §8.8)
                    if l_nom[j, i] or l_worst[j, i]:
                        ln_surv[j] += ln_certain
                        surv[j] = 0.0
                continue
            q += 1
            lam_x, lam_v, node = lam_x0[i], lam_v0[i], 1
            for j in range(n):
                o = vis[c, j, i] or other[j, i]
                of = p_detect if o else 0.0
                fused = lam_x * meas_var / (lam_x + meas_var)
                lam_x = of * fused + (1.0 - of) * (lam_x + dt**2 * lam_v)
                lam_v = lam_v + (1.0 - of) * grow_v
                node = 2 * node + (1 if o else 0)
                if not use_memo or not filled[q, node]:
                    ln, lw = 1.0 if l_nom[j, i] else 0.0, 1.0 if l_worst[j, i] else 0.0
                    u = _chi2_3_cdf(r_p2 / lam_x) * (p_orient[1, i] if o else p_orient[0, i])
                    p = (1.0 - ln) * lw * (of - 1.0) * (u - 1.0) + ln * (1.0 - of * u)
                    w = reach[i] * (1.0 - of) * (1.0 - u) if ln == 0.0 and lw == 0.0 else 0.0
                    term = np.log1p(-min(max(p + w, 0.0), 1.0 - eps)) if p + w != 0.0 else 0.0
                    if not use_memo:
                        ln_surv[j] += term
                        surv[j] *= 1.0 - p
                        continue
                    filled[q, node], memo_log[q, node], memo_surv[q, node] = True, term, 1.0 - p
                ln_surv[j] += memo_log[q, node]
                surv[j] *= memo_surv[q, node]
        total = 0.0
        for j in range(n):
            total += ln_surv[j] * gamma[j]
            cpe[c, j] = 1.0 - surv[j]
        risk[c] = total
    return risk, cpe


def risk_memo(known: int, steps: int, max_steps: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Empty memo tables of :func:`risk_kernel` for one cycle: ``(filled, ln(1 − p̂), 1 − p̂)`` per known SCE and
    observation prefix (``2^(n+1)`` nodes); none (every term computed) beyond ``max_steps`` steps."""
    nodes = 2 ** (steps + 1) if steps <= max_steps else 1
    return np.zeros((known, nodes), np.bool_), np.empty((known, nodes)), np.empty((known, nodes))

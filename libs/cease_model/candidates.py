"""Candidate vision trajectories for COOS (``genStates``/``genTrajs``, DESIGN.md §8.9).

Aim points come from the three actions — ``a_traj`` (the end effector along the arm's future path), ``a_obs``
(predicted SCE positions) and ``a_safe`` (potential SCEs) — and become per-step target vision states in four
families: hold, go-and-dwell, A-then-B, track. A speed- and acceleration-limited servo follower turns targets into
trajectories, so every candidate is feasible for the heads.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .checks import check_positive
from .coos_kernels import greedy_distinct, servo_follow_kernel
from .rig import RigGeometry


@dataclass(frozen=True)
class ServoLimits:
    """Per-axis head limits: speed (rad/s) and acceleration (rad/s²). Defaults: STS3215 at 12 V, derated."""

    speed: float = np.deg2rad(180.0)
    accel: float = np.deg2rad(1500.0)

    def __post_init__(self) -> None:
        check_positive("servo.speed", self.speed)
        check_positive("servo.accel", self.accel)


def braking_speed(dist: np.ndarray, dv: float, dt: float) -> np.ndarray:
    """Fastest speed from which steps of ``−dv`` per ``dt`` stop within ``dist``: with m whole braking steps the
    head covers ``dt·((m + 1) v − dv m (m + 1) / 2)``; m from the continuous solution ``v²/2a + v dt/2 = dist``."""
    d = np.maximum(dist, 0.0)
    m = np.floor(np.sqrt(0.25 + 2 * d / (dv * dt)) - 0.5)
    return np.minimum((d + dv * dt * m * (m + 1) / 2) / ((m + 1) * dt), (m + 1) * dv)


def servo_step(
    pos: np.ndarray,
    vel: np.ndarray,
    target: np.ndarray,
    dt: float,
    limits: ServoLimits,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of a speed- and acceleration-limited head chasing ``target`` within ``[lower, upper]``.

    The velocity aims at the target but never exceeds the servo speed, the speed from which the head can still stop
    at the target (or before a range limit) decelerating at ``a`` (:func:`braking_speed`), or the change allowed by
    the acceleration limit. Returns the new ``(pos, vel)``.
    """
    dv = limits.accel * dt
    err = np.clip(target, lower, upper) - pos
    want = np.sign(err) * np.minimum(braking_speed(np.abs(err), dv, dt), limits.speed)
    # never faster than the head can stop before a range limit
    want = np.clip(want, -braking_speed(pos - lower, dv, dt), braking_speed(upper - pos, dv, dt))
    vel = vel + np.clip(want - vel, -dv, dv)
    return np.clip(pos + vel * dt, lower, upper), vel


def servo_follow(
    start: np.ndarray, targets: np.ndarray, dt: float, limits: ServoLimits, lower: np.ndarray, upper: np.ndarray
) -> np.ndarray:
    """Trajectories ``(B, n + 1, 2)`` of heads starting at rest at ``start`` and chasing ``targets (B, n, 2)``
    (:func:`servo_step`); ``start``, ``lower``, ``upper``: ``(2,)`` or one per row. Every one is feasible."""
    b = len(targets)
    lower, upper = (np.ascontiguousarray(np.broadcast_to(lim, (b, 2)), dtype=float) for lim in (lower, upper))
    start = np.ascontiguousarray(np.broadcast_to(np.asarray(start, dtype=float), (b, 2)))
    targets = np.ascontiguousarray(targets, dtype=float)
    return servo_follow_kernel(start, targets, dt, limits.speed, limits.accel, lower, upper)  # servo_step, compiled


def aim_points(
    tcp: np.ndarray, sce_x: np.ndarray, sce_v: np.ndarray, potential_x: np.ndarray, horizon: float
) -> tuple[np.ndarray, np.ndarray]:
    """Aim points of the action set and their kind (0 ``a_traj``, 1 ``a_obs``, 2 ``a_safe``).

    ``a_traj``: TCP now, at mid-horizon and at the end; ``a_obs``: each known SCE now and predicted at mid-horizon;
    ``a_safe``: each potential SCE's position.
    """
    n = len(tcp) - 1
    traj = tcp[[0, n // 2, n]]
    obs = np.concatenate([sce_x, sce_x + 0.5 * horizon * sce_v]) if len(sce_x) else np.zeros((0, 3))
    points = np.concatenate([traj, obs, potential_x])
    kind = np.concatenate([np.zeros(len(traj)), np.ones(len(obs)), np.full(len(potential_x), 2)]).astype(int)
    return points, kind


def distinct_aims(rig: RigGeometry, points: np.ndarray, max_aims: int, min_angle: float) -> np.ndarray:
    """Vision states aiming at ``points`` in priority order, dropping any within ``min_angle`` of an earlier one,
    at most ``max_aims``."""
    aims = rig.aim(points) if len(points) else np.zeros((0, 2))
    dirs = rig.direction(aims)
    close = dirs @ dirs.T >= np.cos(min_angle)
    return aims[greedy_distinct(close, max_aims)]


@lru_cache(maxsize=64)
def _pairs(count: int, max_pairs: int) -> tuple[np.ndarray, np.ndarray]:
    """The first ``max_pairs`` index pairs ``i < j`` of ``count`` aims in ``np.triu_indices`` order."""
    ia, ib = np.triu_indices(count, k=1)
    return ia[:max_pairs], ib[:max_pairs]


def candidate_targets(
    rig: RigGeometry,
    current: np.ndarray,
    points: np.ndarray,
    tracks: np.ndarray,
    n: int,
    max_aims: int = 24,
    max_pairs: int = 16,
    min_angle: float = np.deg2rad(6.0),
) -> np.ndarray:
    """Per-step target states ``(B, n, 2)`` for one rig: hold, go-and-dwell to each distinct aim point (in priority
    order, :func:`distinct_aims`), A-then-B over the first aim pairs (half the horizon each), and tracking of each
    moving point (``tracks``: ``(T, n, 3)`` positions at steps 1..n)."""
    aims = distinct_aims(rig, points, max_aims, min_angle)
    families = [np.broadcast_to(current, (1, n, 2)), np.broadcast_to(aims[:, None, :], (len(aims), n, 2))]
    if len(aims) > 1:
        ia, ib = _pairs(len(aims), max_pairs)
        half = n // 2
        pair = np.empty((len(ia), n, 2))
        pair[:, :half] = aims[ia, None, :]
        pair[:, half:] = aims[ib, None, :]
        families.append(pair)
    if len(tracks):
        families.append(rig.aim(tracks))
    return np.concatenate(families)

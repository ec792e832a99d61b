"""Joint trajectories: uniformly sampled, time-parameterised within joint speed and acceleration limits.

A :class:`SampledTrajectory` is ``q`` at ``t0 + k dt`` (linear between samples, held after the end). It is what the
planner publishes and the arm driver follows. Paths are parameterised by TOPP-RA (``toppra``) and checked after;
a straight segment can also be given a minimum-jerk profile of a set duration (the nominal schedule).
"""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from .checks import as_finite


@functools.cache
def load_toppra() -> ModuleType:
    """``toppra``, imported on first use (it pulls in matplotlib: ~1 s a process that never plans need not pay; the
    planner service loads it when it starts, so that its first replan does not wait for it)."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    return toppra


@dataclass(frozen=True)
class JointLimits:
    """Per-joint speed (rad/s) and acceleration (rad/s²) limits."""

    velocity: np.ndarray
    acceleration: np.ndarray

    def scaled(self, velocity_scale: float, acceleration_scale: float = 1.0) -> JointLimits:
        return JointLimits(self.velocity * velocity_scale, self.acceleration * acceleration_scale)


@dataclass(frozen=True)
class SampledTrajectory:
    """``q[k]`` at ``t0 + k dt`` (seconds on the cell's clock)."""

    t0: float
    dt: float
    q: np.ndarray

    @property
    def end(self) -> float:
        return self.t0 + self.dt * (len(self.q) - 1)

    @property
    def goal(self) -> np.ndarray:
        return self.q[-1]

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """Configurations ``(N, nq)`` at times ``t`` (held at the ends)."""
        s = np.clip((np.atleast_1d(np.asarray(t, float)) - self.t0) / self.dt, 0.0, len(self.q) - 1)
        k = np.minimum(s.astype(np.int64), len(self.q) - 2) if len(self.q) > 1 else np.zeros(len(s), np.int64)
        frac = (s - k)[:, None]
        nxt = np.minimum(k + 1, len(self.q) - 1)
        return self.q[k] * (1.0 - frac) + self.q[nxt] * frac

    def velocity(self, t: float) -> np.ndarray:
        """Joint velocity at ``t`` (the slope of the sample interval containing it; zero after the end)."""
        if t >= self.end or len(self.q) < 2:
            return np.zeros(self.q.shape[1])
        k = int(np.clip((t - self.t0) // self.dt, 0, len(self.q) - 2))
        return (self.q[k + 1] - self.q[k]) / self.dt

    def then(self, tail: SampledTrajectory) -> SampledTrajectory:
        """This trajectory followed by ``tail``, which must start where and when this one ends (same ``dt``)."""
        joined = abs(tail.t0 - self.end) <= 1e-6 and np.abs(tail.q[0] - self.goal).max() <= 1e-6
        if abs(tail.dt - self.dt) > 1e-12 or not joined:
            raise ValueError("tail: must start at this trajectory's end (time, configuration) with the same dt")
        return SampledTrajectory(self.t0, self.dt, np.concatenate([self.q, tail.q[1:]]))


@dataclass(frozen=True)
class ArmTrajectory:
    """A task's schedule: piecewise-linear joint trajectory through ``waypoints`` at ``times``, optionally looping."""

    times: np.ndarray
    waypoints: np.ndarray
    loop: bool

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        t0, t1 = self.times[0], self.times[-1]
        if self.loop and t1 > t0:
            t = t0 + (t - t0) % (t1 - t0)
        return np.stack([np.interp(t, self.times, self.waypoints[:, k]) for k in range(6)], axis=-1)


def hold(q: np.ndarray, t0: float, dt: float = 0.01) -> SampledTrajectory:
    """Stand still at ``q``."""
    return SampledTrajectory(t0, dt, np.asarray(q, float)[None, :].copy())


def min_jerk_segment(
    q0: np.ndarray, q1: np.ndarray, duration: float, limits: JointLimits, t0: float, dt: float = 0.01
) -> SampledTrajectory:
    """Straight joint-space segment rest to rest with the minimum-jerk profile (:func:`min_jerk`), lasting
    ``duration`` or longer if the limits need it (:func:`min_jerk_duration`)."""
    q0, q1 = np.asarray(q0, float), np.asarray(q1, float)
    duration = max(duration, min_jerk_duration(q1 - q0, limits), dt)
    times = np.append(np.arange(0.0, duration, dt), duration)
    q = q0 + min_jerk(times / duration)[:, None] * (q1 - q0)
    return resample(times, q, t0, dt)


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``s = 10τ³ − 15τ⁴ + 6τ⁵`` (τ in [0, 1])."""
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def min_jerk_duration(delta: np.ndarray, limits: JointLimits) -> float:
    """The shortest minimum-jerk move by ``delta`` within ``limits`` (peak speed ``1.875 Δ/T``, peak acceleration
    ``5.774 Δ/T²``)."""
    delta = np.abs(delta)
    return max(
        float(np.max(1.875 * delta / limits.velocity)), float(np.max(np.sqrt(5.7735 * delta / limits.acceleration)))
    )


def joined(traj: SampledTrajectory, gap: np.ndarray, t: float, limits: JointLimits) -> SampledTrajectory:
    """``traj`` from time ``t`` on (from its start if later), offset by ``gap`` there, the offset fading out along
    a minimum-jerk profile within half of ``limits``: a trajectory that starts off where the arm is joins it without
    a jump (the rest of the limits left to ``traj``'s own motion)."""
    start = max(t, traj.t0)
    span = max(min_jerk_duration(gap, limits.scaled(0.5, 0.5)), traj.dt)
    t0 = traj.t0 + traj.dt * np.floor((start - traj.t0) / traj.dt)  # on traj's grid, from the sample before ``t``
    times = t0 + traj.dt * np.arange(int(np.ceil((max(traj.end, start + span) - t0) / traj.dt - 1e-9)) + 1)
    fade = 1.0 - min_jerk(np.clip((times - start) / span, 0.0, 1.0))
    return SampledTrajectory(float(t0), traj.dt, traj(times) + fade[:, None] * np.asarray(gap, float))


def resample(times: np.ndarray, q: np.ndarray, t0: float, dt: float) -> SampledTrajectory:
    """Samples at ``times`` (from 0) on the uniform clock ``t0 + k dt``, the last one included."""
    n = int(np.ceil(times[-1] / dt - 1e-9)) + 1
    grid = np.minimum(np.arange(n) * dt, times[-1])
    qs = np.stack([np.interp(grid, times, q[:, j]) for j in range(q.shape[1])], axis=-1)
    return SampledTrajectory(t0, dt, qs)


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """Waypoints ``(M, nq)`` with extra points so that no step exceeds ``step`` (rad, max-norm)."""
    out = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(int(np.ceil(np.max(np.abs(b - a)) / step)), 1)
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


# TOPP-RA meets its constraints at its grid points; between them the spline's curvature can push the sampled speed
# or acceleration a few percent over, so it is given this share of the limits
TOPP_LIMIT_SHARE = 0.9
TOPP_MIN_ARC = 1e-3  # rad: a shorter path is a minimum-jerk step (TOPP-RA's spline is ill-conditioned over it)


def time_parameterize(path: np.ndarray, limits: JointLimits, t0: float, dt: float = 0.01) -> SampledTrajectory:
    """Time-optimal rest-to-rest motion along a joint path within the limits (TOPP-RA through a spline of the
    densified path). Raises ``ValueError`` if TOPP-RA finds no parameterisation."""
    path = as_finite("path", np.asarray(path, float))
    dense = densify(path, 0.05)
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))]
    keep = np.r_[True, np.diff(arc) > 1e-9]
    dense, arc = dense[keep], arc[keep]
    if len(dense) < 2:
        return hold(path[-1], t0, dt)
    if arc[-1] < TOPP_MIN_ARC:  # e.g. a replan from just short of the goal (evaluation scene 14467)
        return min_jerk_segment(dense[0], dense[-1], 0.0, limits, t0, dt)
    toppra = load_toppra()
    spline = toppra.SplineInterpolator(arc, dense)
    v_max, a_max = TOPP_LIMIT_SHARE * limits.velocity, TOPP_LIMIT_SHARE * limits.acceleration
    vel = np.stack([-v_max, v_max], axis=-1)
    acc = np.stack([-a_max, a_max], axis=-1)
    constraints = [toppra.constraint.JointVelocityConstraint(vel), toppra.constraint.JointAccelerationConstraint(acc)]
    algo = toppra.algorithm.TOPPRA(constraints, spline, parametrizer="ParametrizeConstAccel")
    traj = algo.compute_trajectory(0.0, 0.0)
    if traj is None:
        raise ValueError("path: TOPP-RA found no time parameterisation within the limits")
    times = np.append(np.arange(0.0, traj.duration, dt), traj.duration)
    q = traj(times)
    q[-1] = dense[-1]
    return resample(times, q, t0, dt)


def brake_along(traj: SampledTrajectory, t: float, limits: JointLimits) -> SampledTrajectory:
    """Stop on the geometric path of ``traj`` from time ``t`` (a category-2 stop along the path): the path speed
    ``τ̇`` falls linearly from 1 to 0 over ``T``, so the joint acceleration is ``q″ τ̇² − q′ / T`` with
    ``τ̇² = 1 − 2σ / T`` at path time ``σ`` past ``t``. ``T`` is the shortest that keeps the braking within ``a`` at
    every sample of the stretch covered (``σ ≤ T / 2``), and at least ``|q′| / a``: where the path speeds up along a
    joint's motion (``q̃″ > 0``), ``T (a + q̃″) ≥ |q′| + 2 q̃″ σ`` — its own acceleration helps the brake at first;
    where it slows, ``|q′| / T ≤ a − |q̃″|``, with at least ``a / 4`` left (a path braking harder than ``3a / 4`` lets
    the brake exceed ``a`` by the difference). Returns the motion from ``t``."""
    qd = np.abs(traj.velocity(t))
    if not qd.any():
        return SampledTrajectory(t, traj.dt, traj(t))
    a, dt = limits.acceleration, traj.dt
    brake = shortest = float(np.max(qd / a))
    rows = int(np.ceil(0.5 * brake / dt)) + 1
    for _ in range(10):  # T grows with the stretch it must cover: until the stretch checked covers T / 2
        ahead = traj(t + np.arange(-1, rows + 1) * dt)
        speed = (ahead[2:] - ahead[:-2]) / (2 * dt)  # q′ at t, t + dt, …
        along = np.diff(ahead, 2, axis=0) / dt**2 * np.sign(speed)  # q″ along the motion there
        sigma = np.arange(rows)[:, None] * dt
        need = (np.abs(speed) + 2 * np.maximum(along, 0.0) * sigma) / np.maximum(a + along, 0.25 * a)
        brake = max(float(need.max()), shortest)
        checked, rows = rows, int(np.ceil(0.5 * brake / dt)) + 1
        if rows <= checked:
            break
    n = max(int(np.ceil(brake / dt)), 1)
    tau = np.minimum(np.arange(n + 1) * dt, brake)  # the last step ends at T, where the path speed reaches 0
    travelled = tau - 0.5 * tau**2 / brake  # path time covered at speed 1 − τ/T, at most T / 2
    q = traj(t + travelled)
    return SampledTrajectory(t, traj.dt, q)


def scale_rate_bounds(speed: np.ndarray, curve: np.ndarray, k: float, acceleration: np.ndarray) -> tuple[float, float]:
    """The range of ``k'``, the rate of change of the speed scale ``k`` of a path followed in path time, that keeps
    every joint's acceleration ``k' q' + k² q''`` within ``± a``: ``speed`` ``q'`` and ``curve`` ``q''`` are the
    path's signed derivatives in path time. A path accelerating at its limit can be slowed at up to twice the limit's
    rate (its own acceleration turned into braking), one cruising at the limit's, one braking only at what it leaves
    spare. Keeping ``k`` is always allowed: where the path itself is beyond the limits at ``k`` it is the path's own
    excess, never a reason to speed up or to brake past the limit. ``(−inf, inf)`` with no joint moving."""
    moving = np.abs(speed) > 1e-9
    if not moving.any():
        return -np.inf, np.inf
    s, c, a = speed[moving], curve[moving], acceleration[moving]
    ends = np.stack([(-a - k * k * c) / s, (a - k * k * c) / s])
    lo, hi = float(ends.min(axis=0).max()), float(ends.max(axis=0).min())
    return (min(lo, 0.0), max(hi, 0.0)) if lo <= hi else (0.0, 0.0)


def within_limits(traj: SampledTrajectory, limits: JointLimits, tolerance: float = 1.05) -> bool:
    """Whether the sampled speeds and accelerations stay within ``tolerance`` × the limits."""
    if len(traj.q) < 3:
        return True
    v = np.diff(traj.q, axis=0) / traj.dt
    a = np.diff(v, axis=0) / traj.dt
    fast = np.abs(v) > limits.velocity * tolerance
    return not fast.any() and bool(np.all(np.abs(a) <= limits.acceleration * tolerance))

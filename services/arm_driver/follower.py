"""Path-time following of joint trajectories: the part every arm backend shares.

A :class:`Follower` holds the trajectory being followed and its path time ``tau``. Without speed scaling the path
time is the clock; with it, ``tau`` advances by ``k dt`` per tick. A stop replaces the trajectory by a brake along
its path within the acceleration limits (:func:`cease_model.trajectory.brake_along`) and then a hold.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cease_model.trajectory import JointLimits, SampledTrajectory, brake_along, hold, joined

Trajectory = Callable[[np.ndarray | float], np.ndarray]


class Follower:
    def __init__(self, initial: np.ndarray, limits: JointLimits, scaled: bool = False) -> None:
        self.limits, self.scaled = limits, scaled
        self.trajectory: Trajectory = hold(np.asarray(initial, float), 0.0)
        self.tau, self.k = 0.0, 1.0
        self.braking = False

    def follow(self, trajectory: Trajectory) -> None:
        """Follow ``trajectory`` from the present path time; a sampled one starting off the present set-point (within
        the driver's ``start_tolerance``) is joined to it without a jump (:func:`cease_model.trajectory.joined`)."""
        if isinstance(trajectory, SampledTrajectory):
            gap = self.trajectory(self.tau)[0] - trajectory(self.tau)[0]
            if np.abs(gap).max() > 1e-9:
                trajectory = joined(trajectory, gap, self.tau, self.limits)
        self.trajectory, self.braking = trajectory, False

    def stop(self) -> None:
        """Brake along the current path from the present path time, then hold."""
        dt, tau = 0.01, self.tau  # the look-ahead starts a step early: brake_along reads the path's curvature there
        ahead = SampledTrajectory(tau - dt, dt, self.trajectory(tau - dt + dt * np.arange(int(4.0 / dt))))
        self.trajectory, self.braking = brake_along(ahead, tau, self.limits), True

    def stopped(self) -> bool:
        """At rest at the end of a brake or a hold."""
        traj = self.trajectory
        return isinstance(traj, SampledTrajectory) and self.tau >= traj.end

    def advance(self, now: float, dt: float) -> np.ndarray:
        """Move the path time to ``now`` (or by ``k dt`` when scaled) and return the set-point there."""
        self.tau = self.tau + self.k * dt if self.scaled else now
        return self.trajectory(self.tau)[0]

    def ahead(self, dt: float, steps: int) -> np.ndarray:
        """Set-points over the next ``steps`` × ``dt`` of path time."""
        return self.trajectory(self.tau + dt * np.arange(steps + 1))

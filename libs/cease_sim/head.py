"""A simulated pan-tilt head: two servos with speed and acceleration limits, encoder quantisation and backlash.

It implements the servo driver's head interface (``command``, ``step``, ``read``), which the Feetech serial
driver implements too; ``truth`` (the camera's real angles, backlash included) exists only in simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from cease_model.candidates import ServoLimits
from cease_model.coos_kernels import braking_speed_one, np_max, np_min


class SimulatedHead:
    """Motor angles chase the goal; the camera lags them inside a backlash dead band; encoders quantise them."""

    def __init__(
        self,
        initial: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        limits: ServoLimits | None = None,
        steps_per_rev: int = 4096,
        backlash: float = np.deg2rad(1.0),
    ) -> None:
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.limits = limits or ServoLimits()
        self.resolution = 2 * np.pi / steps_per_rev
        self.backlash = backlash
        self.motor = np.clip(np.asarray(initial, float), self.lower, self.upper)
        self.camera = self.motor.copy()
        self.velocity = np.zeros(2)
        self.goal = self.motor.copy()

    def command(self, goal: np.ndarray) -> None:
        """Set the goal angles (clamped to the limits)."""
        self.goal = np.clip(np.asarray(goal, float), self.lower, self.upper)

    def step(self, dt: float) -> None:
        """Advance the motors by ``dt`` seconds; the camera follows outside the backlash dead band."""
        lim = self.limits
        self.motor, self.velocity, self.camera = _step(
            self.motor, self.velocity, self.goal, self.camera, dt, lim.speed, lim.accel, self.lower, self.upper,
            self.backlash / 2,
        )  # fmt: skip

    def read(self) -> np.ndarray:
        """Encoder angles: the motor angles quantised to whole steps."""
        return np.clip(np.round(self.motor / self.resolution) * self.resolution, self.lower, self.upper)

    def truth(self) -> np.ndarray:
        return self.camera.copy()


@numba.njit(cache=True)
def _step(motor, velocity, goal, camera, dt, speed, accel, lower, upper, half):  # pragma: no cover - compiled
    """:meth:`SimulatedHead.step` in one pass: ``candidates.servo_step``, then the camera clipped to the backlash
    band around the motors; new ``(motor, velocity, camera)`` arrays, numpy's results to the bit."""
    n = len(motor)
    pos, vel, cam = np.empty(n), np.empty(n), np.empty(n)
    dv = accel * dt
    for a in range(n):
        lo, hi, p, v = lower[a], upper[a], motor[a], velocity[a]
        err = np_min(np_max(goal[a], lo), hi) - p
        sign = 1.0 if err > 0 else (-1.0 if err < 0 else (err if err != err else 0.0))
        want = sign * np_min(braking_speed_one(abs(err), dv, dt), speed)
        want = np_min(np_max(want, -braking_speed_one(p - lo, dv, dt)), braking_speed_one(hi - p, dv, dt))
        vel[a] = v + min(max(want - v, -dv), dv)
        pos[a] = np_min(np_max(p + vel[a] * dt, lo), hi)
        cam[a] = np_min(np_max(camera[a], pos[a] - half), pos[a] + half)
    return pos, vel, cam


@dataclass(frozen=True)
class SimHeadSettings:
    """The simulated head: 4096-step encoders and 1° backlash (DESIGN.md §9)."""

    steps_per_rev: int = 4096
    backlash_deg: float = 1.0


def simulated_head(settings: SimHeadSettings, ctx) -> SimulatedHead:
    """The head of ``ctx.rig`` at its initial vision state, within the rig's limits and the servo limits."""
    g = ctx.rig.geometry
    return SimulatedHead(
        ctx.rig.initial, g.lower, g.upper, ctx.servo, settings.steps_per_rev, np.deg2rad(settings.backlash_deg)
    )

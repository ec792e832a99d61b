"""Motions of scenario files: constant, periodic (``mean + amplitude · sin(2π t / period + phase)``), keyframes."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Motion:
    """A scalar or vector function of time, from a scenario's motion table (already schema-checked)."""

    kind: str
    mean: np.ndarray
    amplitude: np.ndarray
    period: float
    phase: float
    times: np.ndarray
    values: np.ndarray
    loop: bool

    @staticmethod
    def from_spec(spec: dict[str, Any], name: str, zero: float | list[float] = 0.0) -> Motion:
        kind = spec["type"]
        z = np.asarray(zero, dtype=float)
        if kind == "keyframes":
            times, values = np.asarray(spec["times"], float), np.asarray(spec["values"], float)
            if len(times) != len(values):
                raise ValueError(f"{name}.values: {len(values)} values for {len(times)} times")
            if np.any(np.diff(times) <= 0):
                raise ValueError(f"{name}.times: must be strictly increasing, got {times.tolist()}")
            return Motion(kind, z, z, 1.0, 0.0, times, values, bool(spec.get("loop", False)))
        mean = np.asarray(spec.get("mean", spec.get("value", zero)), float)
        amp = np.asarray(spec.get("amplitude", 0.0 * z), float)
        period = float(spec.get("period", 1.0))
        phase = np.deg2rad(float(spec.get("phase_deg", 0.0)))
        return Motion(kind, mean, amp, period, phase, np.zeros(0), np.zeros(0), False)

    def __call__(self, t: float) -> np.ndarray:
        if self.kind == "keyframes":
            t0, t1 = self.times[0], self.times[-1]
            if self.loop and t1 > t0:
                t = t0 + (t - t0) % (t1 - t0)
            if self.values.ndim == 1:
                return np.interp(t, self.times, self.values)
            return np.array([np.interp(t, self.times, self.values[:, k]) for k in range(self.values.shape[1])])
        if self.kind == "constant":
            return self.mean
        return self.mean + self.amplitude * np.sin(2 * np.pi * t / self.period + self.phase)

"""The head interface the servo driver drives: the simulated head and the Feetech serial driver implement it."""

from __future__ import annotations

from typing import Protocol

import numpy as np


class PanTiltHead(Protocol):
    lower: np.ndarray
    upper: np.ndarray

    def command(self, goal: np.ndarray) -> None:
        """Set goal angles (rad, pan and tilt); the head clamps them to its limits."""

    def step(self, dt: float) -> None:
        """Advance by ``dt`` (simulation) or exchange one command/read cycle (hardware)."""

    def read(self) -> np.ndarray:
        """Present angles from the encoders (rad)."""

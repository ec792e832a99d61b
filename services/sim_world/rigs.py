"""What the sim world needs of a rig: its name, geometry, start, camera model, rate and noise."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cease_model.camera import PinholeCamera
from cease_model.rig import RigGeometry


@dataclass(frozen=True)
class SimRig:
    name: str
    geometry: RigGeometry
    initial: np.ndarray
    camera: PinholeCamera
    rate_hz: float
    noise: bool


def sim_rigs(description: Any) -> tuple[SimRig, ...]:
    """The sim world's view of a cell description's rigs."""
    return tuple(
        SimRig(r.name, r.geometry, r.initial, r.camera.pinhole, r.camera.rate_hz, r.camera.noise)
        for r in description.rigs
    )

"""The default cell of DESIGN.md §9: two rigs beside the arm's base, facing the workspace in front (+x)."""

from __future__ import annotations

import numpy as np

from .candidates import ServoLimits
from .coos import Coos, CoosParams
from .rig import RigGeometry
from .safe_region import SafeRegionGrid

RIG_NAMES = ("left", "right")
RIG_PAN_LIMITS = (np.deg2rad(-150.0), np.deg2rad(150.0))
RIG_TILT_LIMITS = (np.deg2rad(-60.0), np.deg2rad(80.0))


def default_rigs() -> tuple[RigGeometry, ...]:
    """Rigs at (0, ±0.45, 0.30) m, yaw 0, pan ±150°, tilt −60° (up) … +80° (down), D435-like camera."""
    return tuple(
        RigGeometry(
            position=np.array([0.0, y, 0.30]),
            pan_limits=RIG_PAN_LIMITS,
            tilt_limits=RIG_TILT_LIMITS,
            camera_offset=np.array([0.02, 0.0, 0.03]),
        )
        for y in (0.45, -0.45)
    )


def default_coos(params: CoosParams | None = None, servo: ServoLimits | None = None) -> Coos:
    """A COOS planner on the default rigs with 5° safe-region grids."""
    params = params or CoosParams()
    if servo is not None:
        params = CoosParams(**{**params.__dict__, "servo": servo})
    rigs = default_rigs()
    return Coos(rigs, tuple(SafeRegionGrid(r) for r in rigs), params)

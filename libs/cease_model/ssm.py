"""Speed and separation monitoring (ISO/TS 15066 §5.5.4): the protective separation distance and the robot speed it
allows, from the distance between the arm and the nearest SCE envelope.

Eq. (1) of ISO/TS 15066 with a constant-deceleration stop (stopping distance ``v_r T_s / 2``):
``S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z_d + Z_r``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import capsule_clearance


@dataclass(frozen=True)
class SsmParams:
    """ISO/TS 15066 names: ``v_h`` human speed (EN ISO 13855: 1.6 m/s), ``T_r`` reaction time (perception to
    the driver), ``T_s`` stopping time, ``C`` intrusion distance, ``Z_d + Z_r`` position uncertainties."""

    v_h: float = 1.6
    t_r: float = 0.1
    t_s: float = 0.3
    c: float = 0.05
    z: float = 0.05
    rate: float = 0.5  # 1/s: how fast the speed scale may change (keeps the added acceleration small)


def protective_separation(v_r: np.ndarray | float, p: SsmParams) -> np.ndarray:
    """``S_p`` (m) for a robot moving at ``v_r`` (m/s) toward the person (ISO/TS 15066 eq. 1)."""
    return p.v_h * (p.t_r + p.t_s) + np.asarray(v_r) * (p.t_r + 0.5 * p.t_s) + p.c + p.z


def allowed_speed(separation: np.ndarray | float, p: SsmParams) -> np.ndarray:
    """The largest ``v_r`` with ``S_p(v_r) ≤ separation`` (eq. 1 solved for ``v_r``), at least 0."""
    room = np.asarray(separation) - p.v_h * (p.t_r + p.t_s) - p.c - p.z
    return np.maximum(room / (p.t_r + 0.5 * p.t_s), 0.0)


def speed_scale(separation: float, v_r: float, p: SsmParams) -> float:
    """The factor on the planned speed that keeps the separation protective: ``min(1, allowed / v_r)``."""
    if v_r <= 1e-9:
        return 1.0
    return float(min(1.0, allowed_speed(separation, p) / v_r))


def separation(x: np.ndarray, radius: np.ndarray, caps: np.ndarray) -> float:
    """Smallest distance from the arm's capsules ``(C, 7)`` to the SCE envelopes (centres ``x``, ``radius``)."""
    if len(x) == 0:
        return float("inf")
    return float(np.min(capsule_clearance(np.asarray(x, float), caps[None]) - np.asarray(radius)))

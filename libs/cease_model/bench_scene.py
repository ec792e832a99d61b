"""A reproducible planning scene at the default size, for the COOS benchmark and tests.

The arm sweeps its tool across the table in front (joint 1 from −0.8 to 0.8 rad); a person stands in front with
five tracked parts (Body, RA, RH, LA, LH) reaching toward the arm; each rig has looked in one direction for the
last second, so the rest of its safe region has shrunk and spawns potential SCEs.
"""

from __future__ import annotations

import numpy as np

from .arm import ArmModel, load_jaka_zu7
from .coos import Coos, PlanningInput
from .safe_region import initial_safe_region, t_s, visible_free_depth
from .sce import SCEs, isotropic_cov

SWEEP_CENTRE = np.array([0.0, 0.9, -1.5, 0.6, -1.57, 0.0])
PART_NAMES = ("Body", "RA", "RH", "LA", "LH")
PART_RADII = np.array([0.20, 0.06, 0.05, 0.06, 0.05])


def sweep_trajectory(t: np.ndarray, period: float = 4.0) -> np.ndarray:
    """Joint configurations ``(len(t), 6)``: joint 1 swings ±0.8 rad with ``period``, the rest held."""
    q = np.tile(SWEEP_CENTRE, (len(t), 1))
    q[:, 0] = 0.8 * np.sin(2 * np.pi * np.asarray(t) / period)
    return q


def person_sces(rng: np.random.Generator) -> SCEs:
    """Five SCEs of a person about 1 m in front of the arm, hands moving toward it, with jitter from ``rng``."""
    x = np.array([[1.05, 0.0, 0.95], [0.85, 0.25, 0.85], [0.70, 0.25, 0.55], [0.85, -0.25, 0.85], [0.65, -0.2, 0.5]])
    v = np.array([[0.0, 0.2, 0.0], [-0.2, 0.0, -0.1], [-0.5, 0.0, -0.2], [-0.2, 0.0, -0.1], [-0.6, 0.1, -0.2]])
    x = x + rng.normal(0.0, 0.05, x.shape)
    v = v + rng.normal(0.0, 0.05, v.shape)
    sig = np.tile([0.05, 0.2, 0.2, 0.5], (5, 1)) * rng.uniform(0.8, 1.5, (5, 1))
    return SCEs(x, np.zeros((5, 3)), v, np.zeros((5, 3)), isotropic_cov(sig), np.full(5, 0.5), PART_RADII, np.zeros(5))


def coos_bench_input(coos: Coos, seed: int = 0, arm: ArmModel | None = None) -> PlanningInput:
    """Planning input at a random phase of the sweep; safe regions after 1 s of looking one way (30 Hz)."""
    rng = np.random.default_rng(seed)
    arm = arm or load_jaka_zu7()
    p = coos.params
    t0 = rng.uniform(0.0, 4.0)
    q = sweep_trajectory(t0 + p.dt * np.arange(p.steps + 1))
    caps = arm.capsule_segments(q)
    states = np.stack([rig.clip(rng.uniform(rig.lower, rig.upper) * 0.5) for rig in coos.rigs])
    regions = []
    for grid, s in zip(coos.grids, states, strict=True):
        depth = initial_safe_region(grid, p.d_max)
        seen = visible_free_depth(grid, s, caps[0], p.d_max)
        for _ in range(30):
            update = t_s(depth, grid, p.potentials.v_max, 1 / 30, seen)
            depth = update.depth
        regions.append(update)
    return PlanningInput(states, caps, arm.tcp_positions(q), person_sces(rng), tuple(regions))

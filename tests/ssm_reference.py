"""The arm driver's SSM step with the cloud points as it was before ``ssm_directed.directed_inputs`` (issue 15):
every point an envelope of the one list, ``point_owners`` in numpy. ``test_ssm_clouds.py`` checks the shipped step
gives the same scale to the last bit; ``cease bench ssm`` times both in a source tree."""

from __future__ import annotations

import numpy as np

from cease_model.geometry import point_segment_distance
from cease_model.ssm import SsmParams
from cease_model.ssm_directed import directed_scale, directed_speeds


def point_owners(points: np.ndarray, seg: np.ndarray, radius: np.ndarray) -> np.ndarray:
    points = np.asarray(points, float).reshape(-1, 3)
    if len(seg) == 0 or len(points) == 0:
        return np.full(len(points), -1)
    seg = np.asarray(seg, float)
    dist, _ = point_segment_distance(points[:, None], seg[None, :, 0], seg[None, :, 1])
    gap = dist - np.asarray(radius, float)[None]
    nearest = np.argmin(gap, axis=1)
    return np.where(gap[np.arange(len(points)), nearest] <= 0.0, nearest, -1)


def step(
    envelopes: tuple[np.ndarray, ...],
    points: np.ndarray,
    age: np.ndarray,
    owner: np.ndarray,
    caps: np.ndarray,
    caps_next: np.ndarray,
    dt: float,
    t_s: float,
    p: SsmParams,
) -> float:
    seg, vel, radius, sigma_x, sigma_v = envelopes
    mine, zero = owner >= 0, np.zeros(len(points))
    v, s_v = np.zeros((len(points), 3)), zero.copy()
    v[mine], s_v[mine] = vel[owner[mine]].mean(axis=1), sigma_v[owner[mine]]
    moved = points + v * age[:, None]
    seg = np.concatenate([seg, np.repeat(moved[:, None], 2, axis=1)])
    vel = np.concatenate([vel, np.repeat(v[:, None], 2, axis=1)])
    radius = np.concatenate([radius, np.where(mine, 0.0, p.v_unknown * age)])
    d, v_h, v_r = directed_speeds(seg, vel, caps, caps_next, dt)
    v_h[np.concatenate([np.zeros(len(sigma_x), bool), ~mine])] = p.v_unknown
    return directed_scale(d - radius, v_h, v_r, np.concatenate([sigma_x, zero]), np.concatenate([sigma_v, s_v]), t_s, p)

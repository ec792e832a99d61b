"""Lookout points (cease_model.lookout) and their term in COOS's J."""

from dataclasses import replace

import numpy as np
import pytest

from cease_model.bench_scene import SWEEP_CENTRE
from cease_model.coos import Coos, CoosParams, PlanningInput
from cease_model.lookout import (
    NEVER,
    LookoutParams,
    advance_ages,
    lookout_points,
    lookout_term,
    lookout_weights,
    plan_staleness,
)
from cease_model.safe_region import initial_safe_region, t_s
from cease_model.sce import SCEs

TABLE = np.array([[-0.4, -1.0, -0.05, 0.8, 1.0, 0.0]])
ON = LookoutParams(weight=1.0)


def test_points_ring_the_base_and_keep_off_the_boxes() -> None:
    every = lookout_points(ON, np.zeros((0, 6)))
    assert len(every) == 4 * 18  # rings 1, 1.5, 2, 2.5 m, every 20°
    np.testing.assert_allclose(np.sort(np.unique(np.round(np.hypot(every[:, 0], every[:, 1]), 9))), [1, 1.5, 2, 2.5])
    assert np.all(every[:, 2] == ON.height)
    kept = lookout_points(ON, TABLE)
    on_table = (every[:, 0] >= -0.4) & (every[:, 0] <= 0.8) & (np.abs(every[:, 1]) <= 1.0)
    assert on_table.sum() > 0 and len(kept) == len(every) - on_table.sum()
    inside = (kept[:, 0] >= -0.4) & (kept[:, 0] <= 0.8) & (np.abs(kept[:, 1]) <= 1.0)
    assert not inside.any()


def test_params_are_checked() -> None:
    with pytest.raises(ValueError, match="lookout.tau"):
        LookoutParams(tau=0.0)
    with pytest.raises(ValueError, match="lookout.weight"):
        LookoutParams(weight=-1.0)
    with pytest.raises(ValueError, match="outer ≥ inner"):
        LookoutParams(inner=2.0, outer=1.0)


def test_ages_reset_where_seen_and_never_pass_never() -> None:
    ages = advance_ages(np.array([0.5, 2.0, NEVER]), np.array([True, False, False]), 0.1)
    np.testing.assert_allclose(ages, [0.0, 2.1, NEVER])
    assert advance_ages(np.zeros(2), np.zeros(2, bool), np.inf).tolist() == [NEVER, NEVER]  # the first plan


def test_staleness_matches_a_step_by_step_rollout(rng) -> None:
    b, n, m, dt, tau = 6, 10, 7, 0.1, 2.0
    seen = rng.random((b, n, m)) < 0.2
    ages = rng.uniform(0.0, 5.0, m)
    got = plan_staleness(seen, ages, dt, tau)
    for c in range(b):
        age = ages.copy()
        for j in range(n):
            age = np.where(seen[c, j], 0.0, age + dt)
            np.testing.assert_allclose(got[c, j], 1 - np.exp(-age / tau), atol=1e-12)
    assert np.all(plan_staleness(np.zeros((1, n, m), bool), np.full(m, NEVER), dt, tau) == 1.0)


def test_term_rewards_looking_at_stale_points_and_is_off_at_weight_zero(rng) -> None:
    n, m = 10, 12
    ages, weights = np.full(m, 3.0), np.ones(m)
    none, half, every = (np.zeros((n, m), bool) for _ in range(3))
    half[:, : m // 2] = True
    every[:] = True
    term = lookout_term(np.stack([none, half, every]), ages, weights, 0.1, 0.9, ON)
    assert term[0] < term[1] < term[2] == 0.0
    double = lookout_term(np.stack([none, half]), ages, weights, 0.1, 0.9, replace(ON, weight=2.0))
    np.testing.assert_allclose(double, 2 * term[:2])
    assert not lookout_term(np.stack([none]), ages, weights, 0.1, 0.9, LookoutParams()).any()
    # a point nobody can reach soon weighs less
    near, far = (
        lookout_term(np.stack([none]), ages, weights, 0.1, 0.9, ON),
        lookout_term(np.stack([none]), ages, 0.5 * weights, 0.1, 0.9, ON),
    )
    assert near < far < 0


def test_weights_fall_with_the_time_to_reach_the_arm(arm) -> None:
    caps = arm.capsule_segments(np.tile(SWEEP_CENTRE, (11, 1)))
    points = np.array([[1.0, 0.0, 0.3], [2.5, 0.0, 0.3]])
    w = lookout_weights(points, caps, 2.0, 0.05, 10.0)
    assert 0 < w[1] < w[0] < 1
    assert lookout_weights(points, caps, 2.0, 0.05, 0.0).tolist() == [1.0, 1.0]


def _coos(coos: Coos, weight: float) -> Coos:
    params = replace(coos.params, lookout=replace(ON, weight=weight))
    return Coos(coos.rigs, coos.grids, params, lookout=lookout_points(params.lookout, TABLE))


def _input(coos: Coos, arm, ages=None) -> PlanningInput:
    n = coos.params.steps
    q = np.tile(SWEEP_CENTRE, (n + 1, 1))
    seen = tuple(t_s(initial_safe_region(g, 3.0), g, 2.0, 0.1, np.full(g.size, 3.0)) for g in coos.grids)
    return PlanningInput(np.zeros((2, 2)), arm.capsule_segments(q), arm.tcp_positions(q), SCEs.empty(), seen, ages)


def test_seen_now_needs_the_frustum_and_no_arm_in_front(coos, arm) -> None:
    c = _coos(coos, 1.0)
    caps = arm.capsule_segments(SWEEP_CENTRE[None])[0]
    states = np.stack([rig.aim(c.lookout[0]) for rig in c.rigs])
    seen = c.lookout_seen(states, caps)
    assert seen[0]
    behind = np.stack([rig.aim(-c.lookout[0]) for rig in c.rigs])
    far_side = np.linalg.norm(c.lookout - c.lookout[0], axis=1) > 3.0
    assert not c.lookout_seen(behind, caps)[0] and far_side.any()
    wall = np.array([[*(0.5 * (c.rigs[0].position + c.lookout[0])), *(0.5 * (c.rigs[1].position + c.lookout[0])), 0]])
    wall[0, 6] = 0.5  # a fat capsule between both rigs and the point
    assert not c.lookout_seen(states, np.concatenate([caps, wall]))[0]


def test_coos_looks_out_when_nothing_is_at_risk(coos, arm) -> None:
    off, on = _coos(coos, 0.0), _coos(coos, 5.0)
    assert len(off.lookout) == 0 and len(on.lookout) > 0
    # with the weight 0 the objective is the paper's: the same plan as without lookout points
    plain = Coos(coos.rigs, coos.grids, replace(coos.params, lookout=LookoutParams()))
    a, b = off.plan(_input(off, arm)), plain.plan(_input(plain, arm))
    np.testing.assert_array_equal(a.states, b.states)
    assert a.objective == b.objective
    plan = on.plan(_input(on, arm))
    scene = on.scene(_input(on, arm))

    def seen(plan) -> float:  # the share of the points some rig sees during the plan
        look = [on.lookout_visibility(r, plan.states[r][None], scene)[0] for r in range(2)]
        return float((look[0] | look[1]).any(axis=0).mean())

    assert seen(plan) > seen(a) + 0.3  # 0.89 against 0.28 (holding still)
    # points just seen everywhere: nothing to gain, the plan is the paper's again
    fresh = on.plan(_input(on, arm, np.zeros(len(on.lookout))))
    assert fresh.objective > plan.objective


def test_bad_ages_are_rejected_by_name(coos, arm) -> None:
    on = _coos(coos, 1.0)
    m = len(on.lookout)
    with pytest.raises(ValueError, match="lookout_ages"):
        on.plan(_input(on, arm, np.full(m, np.nan)))
    with pytest.raises(ValueError, match="lookout_ages"):
        on.plan(_input(on, arm, np.full(m, -1.0)))
    with pytest.raises(ValueError, match="lookout_ages"):
        on.plan(_input(on, arm, np.zeros(m + 1)))


def test_a_cell_file_and_a_sweep_can_set_it() -> None:
    from cease_cell.params import build
    from cease_sim.campaign.runner import cell_overrides

    got = build(CoosParams, {"lookout": {"weight": 2.0, "tau": 3.0}}, "coos")
    assert got.lookout == replace(LookoutParams(), weight=2.0, tau=3.0)
    with pytest.raises(ValueError, match="coos.lookout.nope"):
        build(CoosParams, {"lookout": {"nope": 1.0}}, "coos")
    swept = cell_overrides({"lookout.weight": 3.0, "lookout.aims": 2.0})["coos_params"]
    assert swept.lookout.weight == 3.0 and swept.lookout.aims == 2 and isinstance(swept.lookout.aims, int)


def test_term_is_the_staleness_rollout_compiled(rng) -> None:
    b, n, m, dt, gamma = 9, 10, 13, 0.1, 0.9
    seen = rng.random((b, n, m)) < 0.3
    ages, weights = rng.uniform(0.0, 6.0, m), rng.uniform(0.2, 1.0, m)
    ages[0] = NEVER
    want = -ON.weight * (plan_staleness(seen, ages, dt, ON.tau) @ (weights / m)) @ gamma ** np.arange(1, n + 1)
    np.testing.assert_allclose(lookout_term(seen, ages, weights, dt, gamma, ON), want, rtol=1e-12, atol=1e-12)

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cease_model.bench_scene import SWEEP_CENTRE, coos_bench_input
from cease_model.coos import CoosParams, PlanningInput
from cease_model.safe_region import initial_safe_region, t_s
from cease_model.sce import SCEs, isotropic_cov


def _all_seen(coos):
    """Safe regions just seen clear everywhere: no potential SCEs."""
    return tuple(t_s(initial_safe_region(g, 3.0), g, 2.0, 0.1, np.full(g.size, 3.0)) for g in coos.grids)


def _sces(x, v, sigma=0.05):
    k = len(x)
    return SCEs(
        x=np.asarray(x, float),
        o=np.zeros((k, 3)),
        v=np.asarray(v, float),
        w=np.zeros((k, 3)),
        cov=isotropic_cov(np.tile([sigma, 0.2, 0.2, 0.5], (k, 1))),
        u=np.full(k, 0.5),
        radius=np.full(k, 0.06),
        potential=np.zeros(k, bool),
    )


def _input(coos, arm, sces, states=None):
    n = coos.params.steps
    q = np.tile(SWEEP_CENTRE, (n + 1, 1))
    states = np.zeros((2, 2)) if states is None else states
    return PlanningInput(states, arm.capsule_segments(q), arm.tcp_positions(q), sces, _all_seen(coos))


def _hold(state, n):
    return np.tile(np.asarray(state, float), (n + 1, 1))


# A hand reaching for the arm from the left front, toward the wrist.
HAND_X, HAND_V = [[0.9, 0.6, 0.3]], [[-0.5, -0.5, -0.1]]


def test_prefers_watching_an_sce_heading_for_the_arm(coos, arm):
    n = coos.params.steps
    inp = _input(coos, arm, _sces(HAND_X, HAND_V))
    scene = coos.scene(inp)
    away = _hold(coos.rigs[0].aim(np.array([-1.0, 1.5, 0.3])), n)
    watch = _hold(coos.rigs[0].aim(np.array(HAND_X[0]) + 0.5 * np.array(HAND_V[0])), n)
    right_away = _hold(coos.rigs[1].aim(np.array([-1.0, -1.5, 0.3])), n)
    assert scene.l_nominal.any() or scene.l_worst.any()  # the hand does threaten the arm
    plan = coos.search([np.stack([away, watch]), right_away[None]], scene)
    np.testing.assert_allclose(plan.states[0], watch)
    assert plan.objective < 0  # Alg. 1's bestJ = 0 would have kept the first candidate (DESIGN.md §8.1)
    # and the search over its own candidates keeps the hand in view wherever the arm does not hide it
    plan = coos.plan(inp)
    vis = coos.visibility(0, plan.states[:1], scene) | coos.visibility(1, plan.states[1:], scene)
    visible_at_all = ~scene.occluded[:, :, 0].all(axis=0)
    assert visible_at_all.sum() >= n - 1
    assert vis[0, visible_at_all, 0].all()


def test_prefers_the_smooth_trajectory_when_risks_tie(coos, arm):
    n = coos.params.steps
    scene = coos.scene(_input(coos, arm, SCEs.empty()))
    hold = _hold([0.3, 0.2], n)
    jerky = hold.copy()
    jerky[1::2, 0] += 0.2  # zigzags 0.2 rad every step (within the servo speed)
    plan = coos.search([np.stack([jerky, hold]), hold[None]], scene)
    np.testing.assert_allclose(plan.states[0], hold)
    assert plan.objective == pytest.approx(0.0)
    assert np.all(plan.cpe == 0)


def test_rigs_are_chosen_jointly(coos, arm):
    """Coordinate ascent reaches the brute-force optimum over all pairs of a small candidate set."""
    n = coos.params.steps
    hands = _sces([[0.9, 0.6, 0.3], [0.9, -0.6, 0.3]], [[-0.5, -0.5, -0.1], [-0.5, 0.5, -0.1]])
    inp = _input(coos, arm, hands)
    scene = coos.scene(inp)
    cands = []
    for rig in coos.rigs:
        aims = rig.aim(np.array([[0.9, 0.6, 0.3], [0.9, -0.6, 0.3], [-1.0, 0.0, 1.5]]))
        cands.append(np.stack([_hold(a, n) for a in aims]))
    plan = coos.search(cands, scene)
    best = -np.inf
    for i, j in itertools.product(range(3), range(3)):
        observed = coos.visibility(0, cands[0][i : i + 1], scene) | coos.visibility(1, cands[1][j : j + 1], scene)
        risk, _ = coos.risk(observed, scene)
        total = risk[0] + coos.smoothness(0, cands[0][i : i + 1])[0] + coos.smoothness(1, cands[1][j : j + 1])[0]
        best = max(best, total)
    assert plan.objective == pytest.approx(best)


def test_cease_is_at_least_as_good_as_the_baselines(coos, arm):
    """From the same start, COOS's J is never below holding still (the ``fixed`` plan when the heads are at their
    fixed states: coordinate ascent starts there) and, summed over scenes, not below TCP tracking."""
    from dataclasses import replace

    from cease_model.policies import make_policy, working_volume_centre

    totals = {"cease": 0.0, "tcp": 0.0}
    for seed in range(6):
        inp = coos_bench_input(coos, seed=seed, arm=arm)
        fixed = make_policy("fixed", coos, fixed_point=working_volume_centre(inp.arm_caps))
        at_fixed = replace(inp, vision_states=fixed.states)
        assert coos.plan(at_fixed).objective >= fixed.plan(at_fixed).objective - 1e-9
        for name in totals:
            totals[name] += make_policy(name, coos).plan(inp).objective
    assert totals["cease"] >= totals["tcp"]


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 1000))
def test_candidates_respect_servo_limits(coos, arm, seed):
    inp = coos_bench_input(coos, seed=seed, arm=arm)
    scene = coos.scene(inp)
    dt, servo = coos.params.dt, coos.params.servo
    for r, trajs in enumerate(coos.candidates(inp, scene)):
        assert len(trajs) >= 30
        np.testing.assert_allclose(trajs[:, 0], np.broadcast_to(inp.vision_states[r], trajs[:, 0].shape))
        coos.rigs[r].check_states(trajs)
        vel = np.diff(trajs, axis=1) / dt
        assert np.abs(vel).max() <= servo.speed * (1 + 1e-9)
        acc = np.diff(np.concatenate([np.zeros_like(vel[:, :1]), vel], axis=1), axis=1) / dt
        assert np.abs(acc).max() <= servo.accel * (1 + 1e-9)


def test_bad_planning_input_names_the_field(coos, arm):
    inp = _input(coos, arm, SCEs.empty())
    with pytest.raises(ValueError, match="vision_states: non-finite"):
        coos.plan(
            PlanningInput(np.array([[np.nan, 0.0], [0.0, 0.0]]), inp.arm_caps, inp.tcp, inp.sces, inp.safe_regions)
        )
    with pytest.raises(ValueError, match=r"vision_states\[1\].*pan .* outside servo limits"):
        coos.plan(PlanningInput(np.array([[0.0, 0.0], [3.0, 0.0]]), inp.arm_caps, inp.tcp, inp.sces, inp.safe_regions))
    with pytest.raises(ValueError, match="tcp: expected shape"):
        coos.plan(PlanningInput(inp.vision_states, inp.arm_caps, inp.tcp[:3], inp.sces, inp.safe_regions))
    with pytest.raises(ValueError, match="coos.gamma"):
        CoosParams(gamma=1.5)

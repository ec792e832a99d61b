"""Issue 15's COOS terms: a look finds a part only with the detector's probability, and tracked parts out of the
arm's reach in the horizon are revisited the sooner the closer they can get."""

from dataclasses import replace

import numpy as np
import pytest
from test_coos import _hold, _input, _sces

from cease_model.coos import Coos
from cease_model.cpe import reach_time, revisit_weight
from cease_model.oue import expected_variance_step, variance_bound_step

FAR_X = [[1.6, 0.9, 0.3]]  # a person's part 1.5 m from the arm, standing still: no threat within 1 s


def test_expected_variance_is_the_bound_step_at_certain_outcomes_and_between_otherwise():
    lam_x, lam_v = np.array([0.04, 0.5]), np.array([0.3, 1.0])
    for d in (0.0, 1.0):
        got = expected_variance_step(lam_x, lam_v, 0.1, np.full(2, d), 2.0, 0.03**2)
        want = variance_bound_step(lam_x, lam_v, 0.1, np.full(2, bool(d)), 2.0, 0.03**2)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
    half_x, _ = expected_variance_step(lam_x, lam_v, 0.1, np.full(2, 0.5), 2.0, 0.03**2)
    seen = variance_bound_step(lam_x, lam_v, 0.1, np.ones(2, bool), 2.0, 0.03**2)[0]
    unseen = variance_bound_step(lam_x, lam_v, 0.1, np.zeros(2, bool), 2.0, 0.03**2)[0]
    assert np.all(seen < half_x) and np.all(half_x < unseen)


def test_reach_time_solves_the_motion_and_the_weight_falls_with_it():
    t = reach_time(np.array([0.0, 1.0, 1.0]), np.array([0.0, 0.0, 1.0]), 2.0)
    np.testing.assert_allclose(t, [0.0, 1.0, (np.sqrt(5.0) - 1.0) / 2], rtol=1e-12)
    w = revisit_weight(np.array([0.0, 1.0, 2.0]), 1.0)
    np.testing.assert_allclose(w, [1.0, np.exp(-1.0), np.exp(-2.0)])
    assert not revisit_weight(np.array([0.5]), 0.0).any()


def _far_scene(coos: Coos, arm, tau: float):
    c = Coos(coos.rigs, coos.grids, replace(coos.params, revisit_tau=tau, a_max=2.0))
    sces = replace(_sces(FAR_X, [[0.0, 0.0, 0.0]], sigma=0.3), u=np.zeros(1))
    return c, c.scene(_input(c, arm, sces))


def test_revisiting_a_far_part_raises_j_only_with_the_term_on(coos, arm):
    n = coos.params.steps
    look = _hold(coos.rigs[0].aim(np.array(FAR_X[0])), n)
    away = _hold(coos.rigs[0].aim(np.array([-1.0, 1.5, 0.3])), n)
    right = _hold(coos.rigs[1].aim(np.array([-1.0, -1.5, 0.3])), n)[None]
    for tau, prefers_look in ((0.0, False), (1.0, True)):
        c, scene = _far_scene(coos, arm, tau)
        assert not (scene.l_nominal.any() or scene.l_worst.any())  # out of reach within the horizon
        risk, cpe = c.risk(c.visibility(0, np.stack([look, away]), scene), scene)
        assert (risk[0] > risk[1]) == prefers_look
        assert not cpe.any()  # the revisit term is in J, never in the CPE
        plan = c.search([np.stack([away, look]), right], scene)
        assert np.allclose(plan.states[0], look) == prefers_look


def test_an_unreliable_detector_makes_longer_looks_worth_more(coos, arm):
    n = coos.params.steps
    hand = np.array([[0.9, 0.6, 0.3]])
    sces = replace(_sces(hand, [[-0.5, -0.5, -0.1]], sigma=0.3), u=np.zeros(1))
    watch = coos.rigs[0].aim(hand[0])
    away = coos.rigs[0].aim(np.array([-1.0, 1.5, 0.3]))
    glance = np.concatenate([_hold(watch, 2)[:2], _hold(away, n - 2)])
    dwell = np.concatenate([_hold(watch, 5)[:5], _hold(away, n - 5)])
    gains = []
    for p_detect in (1.0, 0.5):
        c = Coos(coos.rigs, coos.grids, replace(coos.params, p_detect=p_detect))
        scene = c.scene(_input(c, arm, sces))
        risk, _ = c.risk(c.visibility(0, np.stack([glance, dwell]), scene), scene)
        gains.append(risk[1] - risk[0])
    assert gains[1] > gains[0] >= 0.0


def test_the_kernel_is_the_named_functions(coos, arm, rng):
    """risk_kernel against the plain numpy rollout of the same objective (expected_variance_step, eq. PoE with
    O = p_detect, revisit_weight, log_survival, combine_cpe) on random looks at known SCEs."""
    from cease_model.cpe import combine_cpe, log_survival, poe
    from cease_model.sce import chi2_3_cdf

    c = Coos(coos.rigs, coos.grids, replace(coos.params, a_max=2.0, p_detect=0.6, revisit_tau=1.5))
    x = np.array([[0.9, 0.6, 0.3], [1.6, 0.9, 0.3], [0.6, -0.5, 0.2], [2.0, -1.2, 0.4]])
    v = np.array([[-0.5, -0.5, -0.1], [0.0, 0.0, 0.0], [0.0, 0.3, 0.0], [-0.3, 0.2, 0.0]])
    scene = c.scene(_input(c, arm, replace(_sces(x, v, sigma=0.2), u=np.zeros(4))))
    assert scene.reach.any() and not scene.sces.potential.any()
    vis = rng.random((6, c.params.steps, 4)) < 0.5
    risk, cpe = c.risk(vis, scene)
    p = c.params
    lam_x, lam_v = np.broadcast_to(scene.lam_x, (6, 4)), np.broadcast_to(scene.lam_v, (6, 4))
    want_risk, want_cpe = np.zeros(6), np.zeros((6, p.steps))
    for j in range(p.steps):
        d = p.p_detect * vis[:, j]
        lam_x, lam_v = expected_variance_step(lam_x, lam_v, p.dt, d, p.a_max, p.meas_sigma**2)
        u = chi2_3_cdf(p.r_p**2 / lam_x) * np.where(vis[:, j], scene.p_orient[1], scene.p_orient[0])
        ln, lw = scene.l_nominal[j], scene.l_worst[j]
        pe = poe(ln, lw, d, u)
        w = np.where(~ln & ~lw, scene.reach * (1 - d) * (1 - u), 0.0)
        want_risk += p.gamma ** (j + 1) * log_survival(pe + w, p.eps).sum(axis=1)
        want_cpe[:, j] = combine_cpe(pe)
    np.testing.assert_allclose(risk, want_risk, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cpe, want_cpe, rtol=1e-9, atol=1e-12)


def test_where_no_look_lowers_the_risk_the_rest_bias_turns_the_cameras_to_the_rest_point(coos, arm):
    from cease_model.geometry import angle_between, unit

    rest = np.array([0.4, 0.0, 0.2])  # the working volume's centre, say
    empty = _sces(np.zeros((0, 3)), np.zeros((0, 3)))
    start = np.deg2rad([[-100.0, 30.0], [100.0, 30.0]])  # both looking away from it
    for bias in (0.0, 0.5):
        c = Coos(coos.rigs, coos.grids, replace(coos.params, rest_bias=bias), rest=rest)
        plan = c.plan(_input(c, arm, empty, start))  # nobody known, everything seen free: every plan has J = 0 risk
        for r, rig in enumerate(c.rigs):
            aim = unit(rest - rig.position)
            before, after = (float(angle_between(rig.direction(s), aim)) for s in (start[r], plan.states[r, -1]))
            if bias:  # on its way there within the horizon, as fast as the servos go
                assert after < before - np.deg2rad(30.0), (np.rad2deg(before), np.rad2deg(after))
            else:  # the paper's objective: all plans tie, the first (hold) stays
                np.testing.assert_allclose(plan.states[r], np.tile(start[r], (len(plan.states[r]), 1)))
    assert Coos(coos.rigs, coos.grids, coos.params, rest=rest).rest is None  # no bias: the paper's objective


def test_the_rest_terms_tail_turns_back_a_head_the_horizon_alone_leaves_looking_away(coos, arm):
    from cease_model.geometry import angle_between, unit

    rest = np.array([0.4, 0.0, 0.2])
    empty = _sces(np.zeros((0, 3)), np.zeros((0, 3)))
    start = np.deg2rad([[-150.0, -30.0], [100.0, 30.0]])  # the left head 105° from the rest view (scene 13692's trap)
    aim = unit(rest - coos.rigs[0].position)
    ends = {}
    for tail in (0.0, 1.0):
        c = Coos(coos.rigs, coos.grids, replace(coos.params, rest_bias=0.25, rest_tail=tail), rest=rest)
        plan = c.plan(_input(c, arm, empty, start))
        ends[tail] = float(np.rad2deg(angle_between(c.rigs[0].direction(plan.states[0, -1]), aim)))
    assert ends[0.0] > 100.0  # the turn's smoothness cost outweighs one horizon of the rest term: it stays
    assert ends[1.0] < 10.0  # weighed against the time after the horizon too: back at the rest view
    with pytest.raises(ValueError, match="rest_tail"):
        replace(coos.params, alpha=1.0, rest_tail=1.0)
    with pytest.raises(ValueError, match="rest_tail"):
        replace(coos.params, rest_tail=-1.0)

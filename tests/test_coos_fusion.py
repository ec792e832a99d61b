"""COOS with ``fuse_looks``: every rig that sees a part looks for it, so two rigs on one risky part are worth more
than one (oue.looks_variance_step); off, a part seen by any rig counts as one look (the shipped objective)."""

from dataclasses import replace

import numpy as np
from test_coos import _hold, _input, _sces

from cease_model.coos import Coos
from cease_model.oue import expected_variance_step, looks_variance_step


def test_one_look_is_the_expected_step_and_two_certain_looks_fuse_twice():
    lam_x, lam_v = np.array([0.04, 0.5, 0.01]), np.array([0.3, 1.0, 0.2])
    t, a, r = 0.1, 2.0, 0.03**2
    for looks in (0, 1):
        got_x, got_v, found = looks_variance_step(lam_x, lam_v, t, np.full(3, looks), 0.6, a, r)
        want_x, want_v = expected_variance_step(lam_x, lam_v, t, np.full(3, 0.6 * looks), a, r)
        np.testing.assert_allclose(got_x, want_x, rtol=1e-12)
        np.testing.assert_allclose(got_v, want_v, rtol=1e-12)
        np.testing.assert_allclose(found, 0.6 * looks)
    two_x, two_v, found = looks_variance_step(lam_x, lam_v, t, np.full(3, 2), 1.0, a, r)
    np.testing.assert_allclose(two_x, 1.0 / (1.0 / lam_x + 2.0 / r), rtol=1e-12)  # two measurements fused
    np.testing.assert_array_equal(two_v, lam_v)
    np.testing.assert_array_equal(found, 1.0)
    one_x, _, one = looks_variance_step(lam_x, lam_v, t, np.ones(3, int), 0.6, a, r)
    both_x, _, both = looks_variance_step(lam_x, lam_v, t, np.full(3, 2), 0.6, a, r)
    assert np.all(both_x < one_x) and np.allclose(both, 1.0 - 0.4**2) and np.all(both > one)


def test_the_fusing_kernel_is_the_named_functions(coos, arm, rng):
    """risk_kernel with ``fuse`` against the numpy rollout of looks_variance_step, eq. PoE with O = 1 − (1 − p)^m,
    revisit_weight and log_survival, on random looks of this rig and counts of the others'."""
    from cease_model.cpe import combine_cpe, log_survival, poe
    from cease_model.sce import chi2_3_cdf

    c = Coos(coos.rigs, coos.grids, replace(coos.params, a_max=2.0, p_detect=0.6, revisit_tau=1.5, fuse_looks=True))
    x = np.array([[0.9, 0.6, 0.3], [1.6, 0.9, 0.3], [0.6, -0.5, 0.2], [2.0, -1.2, 0.4]])
    v = np.array([[-0.5, -0.5, -0.1], [0.0, 0.0, 0.0], [0.0, 0.3, 0.0], [-0.3, 0.2, 0.0]])
    scene = c.scene(_input(c, arm, replace(_sces(x, v, sigma=0.2), u=np.zeros(4))))
    p = c.params
    vis = rng.random((6, p.steps, 4)) < 0.5
    other = (rng.random((p.steps, 4)) < 0.5).astype(np.int8)
    risk, cpe = c._risk(vis, other, scene, c._memo(scene))
    lam_x, lam_v = np.broadcast_to(scene.lam_x, (6, 4)), np.broadcast_to(scene.lam_v, (6, 4))
    want_risk, want_cpe = np.zeros(6), np.zeros((6, p.steps))
    for j in range(p.steps):
        looks = vis[:, j] + other[j]
        lam_x, lam_v, found = looks_variance_step(lam_x, lam_v, p.dt, looks, p.p_detect, p.a_max, p.meas_sigma**2)
        u = chi2_3_cdf(p.r_p**2 / lam_x) * np.where(looks > 0, scene.p_orient[1], scene.p_orient[0])
        ln, lw = scene.l_nominal[j], scene.l_worst[j]
        pe = poe(ln, lw, found, u)
        w = np.where(~ln & ~lw, scene.reach * (1 - found) * (1 - u), 0.0)
        want_risk += p.gamma ** (j + 1) * log_survival(pe + w, p.eps).sum(axis=1)
        want_cpe[:, j] = combine_cpe(pe)
    np.testing.assert_allclose(risk, want_risk, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cpe, want_cpe, rtol=1e-9, atol=1e-12)
    off = Coos(c.rigs, c.grids, replace(p, fuse_looks=False))
    np.testing.assert_array_equal(
        off._risk(vis, other, scene, off._memo(scene))[0], off.risk(vis | (other > 0)[None], scene)[0]
    )


def test_a_second_rig_on_a_hand_near_the_arm_is_worth_something_only_when_looks_fuse(coos, arm):
    n = coos.params.steps
    hand = np.array([0.5, 0.0, 0.4])  # held in front of the arm, where both rigs can see it
    sces = _sces([hand], [[0.0, 0.0, 0.0]], sigma=0.1)
    gains = {}
    for fuse in (False, True):
        c = Coos(coos.rigs, coos.grids, replace(coos.params, p_detect=0.6, fuse_looks=fuse))
        scene = c.scene(_input(c, arm, sces))
        assert scene.l_nominal.any() or scene.l_worst.any()  # a threat within the horizon
        watch = [_hold(rig.aim(hand), n) for rig in c.rigs]
        away = _hold(c.rigs[0].aim(np.array([-1.0, 1.5, 0.3])), n)
        other = c.visibility(1, watch[1][None], scene)[0].astype(np.int8)
        assert other.all()  # the right rig sees the hand throughout
        risk, _ = c._risk(c.visibility(0, np.stack([watch[0], away]), scene), other, scene, c._memo(scene))
        gains[fuse] = risk[0] - risk[1]
        plan = c.search([np.stack([away, watch[0]]), watch[1][None]], scene)
        assert np.allclose(plan.states[0], watch[0]) == fuse
    assert gains[False] == 0.0 and gains[True] > 0.0

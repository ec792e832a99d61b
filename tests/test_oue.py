import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cease_model.oue import (
    certainty_update,
    fuse_position,
    grow_covariance,
    invalid_observation_covariance,
    oue_step,
    propagate_state,
    variance_bound_step,
)
from cease_model.sce import COV_O, COV_V, COV_W, COV_X, SCEs, certainty, chi2_3_cdf, isotropic_cov


def test_state_update_hand_values():
    x, o = propagate_state(
        np.array([1.0, 2.0, 3.0]), np.array([1.0, 0, 0]), np.array([0.5, 0, -1.0]), np.array([0, 0, np.pi]), 0.5
    )
    np.testing.assert_allclose(x, [1.25, 2.0, 2.5])
    np.testing.assert_allclose(o, [0, 1.0, 0], atol=1e-12)  # a quarter turn about z in 0.5 s at π rad/s


def test_covariance_growth_hand_values():
    cov = isotropic_cov(np.array([[0.1, 0.2, 0.3, 0.4]]))
    out = grow_covariance(cov, t=0.1, observed=np.array([False]), a_max=5.0)
    np.testing.assert_allclose(out[0, COV_V], (0.09 + 0.01 * 25.0) * np.eye(3))  # Σv + t² a_max² I
    np.testing.assert_allclose(out[0, COV_X], (0.01 + 0.01 * 0.09) * np.eye(3))  # Σx + t² Σv (old)
    np.testing.assert_allclose(out[0, COV_O], cov[0, COV_O])
    np.testing.assert_allclose(out[0, COV_W], cov[0, COV_W])


def test_covariance_growth_is_isotropic_full_rank():
    cov = isotropic_cov(np.array([[0.1, 0.1, 1e-3, 0.1]]))
    out = grow_covariance(cov, 0.1, np.array([False]), 5.0)
    assert np.linalg.matrix_rank(out[0, COV_V] - cov[0, COV_V]) == 3  # not the paper's rank-1 t² a aᵀ


def test_no_growth_when_observed():
    cov = isotropic_cov(np.array([[0.1, 0.2, 0.3, 0.4]]))
    np.testing.assert_allclose(grow_covariance(cov, 0.1, np.array([True]), 5.0), cov)


def test_fusion_of_isotropic_covariances():
    cov = isotropic_cov(np.array([[0.2, 0.1, 0.1, 0.1]]))
    out = fuse_position(cov, 0.01 * np.eye(3), np.array([True]))
    np.testing.assert_allclose(out[0, COV_X], (0.04 * 0.01 / 0.05) * np.eye(3))
    np.testing.assert_allclose(fuse_position(cov, 0.01 * np.eye(3), np.array([False])), cov)


def test_certainty_rules_valid_and_invalid():
    prev = isotropic_cov(np.array([[0.05, 0.1, 0.3, 0.2]]))
    new = prev.copy()
    t, r_p, r_o = 0.2, 0.1, 0.5
    valid = certainty_update(prev, new, t, np.array([True]), r_p, r_o)
    invalid = certainty_update(prev, new, t, np.array([False]), r_p, r_o)
    assert np.isclose(valid[0], certainty(new, r_p, r_o)[0])
    var_x = 0.05**2 + t**2 * 0.3**2  # x* ~ N(x + v t, Σx + t² Σv)
    var_o = 0.1**2 + t**2 * 0.2**2  # o* ~ N(o, Σo + t² Σω)
    assert np.isclose(invalid[0], chi2_3_cdf(r_p**2 / var_x) * chi2_3_cdf(r_o**2 / var_o))
    assert invalid[0] < valid[0]


def test_invalid_observation_covariance_blocks():
    cov = isotropic_cov(np.array([[0.1, 0.2, 0.3, 0.4]]))
    sx, so = invalid_observation_covariance(cov, 0.5)
    np.testing.assert_allclose(sx[0], (0.01 + 0.25 * 0.09) * np.eye(3))
    np.testing.assert_allclose(so[0], (0.04 + 0.25 * 0.16) * np.eye(3))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.lists(st.booleans(), min_size=1, max_size=8))
def test_variance_bound_dominates_matrix_rollout(seed, pattern):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(4, 3, 3)) * 0.2
    cov = (a @ np.swapaxes(a, -1, -2) + 1e-3 * np.eye(3))[None]
    meas = 0.03**2
    lam_x = np.linalg.eigvalsh(cov[0, COV_X])[-1]
    lam_v = np.linalg.eigvalsh(cov[0, COV_V])[-1]
    for seen in pattern:
        obs = np.array([seen])
        cov = fuse_position(grow_covariance(cov, 0.1, obs, 5.0), meas * np.eye(3), obs)
        lam_x, lam_v = variance_bound_step(lam_x, lam_v, 0.1, seen, 5.0, meas)
        assert np.linalg.eigvalsh(cov[0, COV_X])[-1] <= lam_x + 1e-12
        assert np.linalg.eigvalsh(cov[0, COV_V])[-1] <= lam_v + 1e-12


def test_variance_bound_equals_matrix_rollout_for_isotropic():
    cov = isotropic_cov(np.array([[0.05, 0.1, 0.2, 0.1]]))
    lam_x, lam_v = 0.05**2, 0.2**2
    for seen in (False, False, True, False):
        obs = np.array([seen])
        cov = fuse_position(grow_covariance(cov, 0.1, obs, 5.0), 0.03**2 * np.eye(3), obs)
        lam_x, lam_v = variance_bound_step(lam_x, lam_v, 0.1, seen, 5.0, 0.03**2)
    assert np.isclose(cov[0, COV_X, 0, 0], lam_x)
    assert np.isclose(cov[0, COV_V, 0, 0], lam_v)


def test_oue_step_moves_and_decays_unobserved():
    sces = SCEs(
        x=np.zeros((2, 3)),
        o=np.zeros((2, 3)),
        v=np.array([[1.0, 0, 0], [0, 1.0, 0]]),
        w=np.zeros((2, 3)),
        cov=isotropic_cov(np.full((2, 4), 0.05)),
        u=np.array([0.9, 0.9]),
        radius=np.full(2, 0.1),
        potential=np.zeros(2, bool),
    )
    out = oue_step(sces, 0.1, np.array([True, False]), 0.02**2 * np.eye(3), a_max=5.0, r_p=0.1, r_o=0.5)
    np.testing.assert_allclose(out.x, [[0.1, 0, 0], [0, 0.1, 0]])
    assert out.cov[0, COV_X, 0, 0] < sces.cov[0, COV_X, 0, 0]  # observed: fused, smaller
    assert out.cov[1, COV_X, 0, 0] > sces.cov[1, COV_X, 0, 0]  # unobserved: grown
    assert out.u[0] > out.u[1]

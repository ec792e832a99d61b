import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from cease_model.sce import (
    SCEs,
    ball_probability_bound,
    ball_probability_exact,
    ball_probability_iso,
    certainty,
    chi2_3_cdf,
    isotropic_cov,
)


def _monte_carlo(cov: np.ndarray, r: float, n: int, seed: int) -> tuple[float, float]:
    rng = np.random.default_rng(seed)
    e = rng.multivariate_normal(np.zeros(3), cov, size=n)
    p = float(np.mean(np.linalg.norm(e, axis=1) < r))
    return p, np.sqrt(p * (1 - p) / n)


def test_chi2_closed_form_matches_scipy():
    x = np.linspace(0, 20, 101)
    np.testing.assert_allclose(chi2_3_cdf(x), chi2.cdf(x, 3), atol=1e-12)


@pytest.mark.parametrize(
    "cov",
    [
        np.eye(3) * 0.01,  # isotropic
        np.diag([0.001, 0.02, 0.2]),  # elongated
        np.array([[0.02, 0.015, 0.0], [0.015, 0.02, 0.0], [0.0, 0.0, 0.005]]),  # correlated
    ],
    ids=["isotropic", "elongated", "correlated"],
)
def test_exact_certainty_against_monte_carlo(cov):
    p_mc, se = _monte_carlo(cov, 0.2, 400_000, seed=7)
    assert abs(ball_probability_exact(0.2, cov) - p_mc) < 4 * se
    assert ball_probability_bound(0.2, cov) <= ball_probability_exact(0.2, cov) + 1e-9


def test_bound_is_exact_for_isotropic_covariance():
    cov = np.eye(3) * 0.04
    assert np.isclose(ball_probability_bound(0.3, cov), ball_probability_exact(0.3, cov), atol=1e-7)
    assert np.isclose(ball_probability_iso(0.3, 0.2), chi2.cdf((0.3 / 0.2) ** 2, 3))


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(1e-4, 0.5), min_size=3, max_size=3), st.floats(0.05, 0.5))
def test_bound_never_exceeds_exact(eigs, r):
    q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    cov = q @ np.diag(eigs) @ q.T
    assert ball_probability_bound(r, cov) <= ball_probability_exact(r, cov) + 1e-7


def test_certainty_is_product_of_position_and_orientation():
    cov = isotropic_cov(np.array([[0.1, 0.3, 1.0, 1.0]]))
    u = certainty(cov, r_p=0.2, r_o=0.5)
    expected = chi2.cdf((0.2 / 0.1) ** 2, 3) * chi2.cdf((0.5 / 0.3) ** 2, 3)
    assert np.isclose(u[0], expected)


def _one(**over):
    base = dict(
        x=np.zeros((1, 3)),
        o=np.zeros((1, 3)),
        v=np.zeros((1, 3)),
        w=np.zeros((1, 3)),
        cov=isotropic_cov(np.ones((1, 4)) * 0.1),
        u=np.array([0.5]),
        radius=np.array([0.1]),
        potential=np.zeros(1, bool),
    )
    base.update(over)
    return SCEs(**base)


def test_sce_state_is_13d():
    s = _one(x=np.array([[1.0, 2.0, 3.0]]))
    assert s.state.shape == (1, 13)
    np.testing.assert_allclose(s.state[0, :3], [1, 2, 3])
    assert s.state[0, 12] == 0.5


def test_sce_rejects_bad_input_by_field():
    with pytest.raises(ValueError, match="sce.x: non-finite"):
        _one(x=np.array([[np.nan, 0, 0]]))
    with pytest.raises(ValueError, match="sce.cov: not positive definite"):
        _one(cov=np.zeros((1, 4, 3, 3)))
    with pytest.raises(ValueError, match="sce.u: value 1.2"):
        _one(u=np.array([1.2]))
    with pytest.raises(ValueError, match=r"sce.v: expected shape \(1, 3\)"):
        _one(v=np.zeros((2, 3)))

import numpy as np
import pytest

from cease_model.cpe import (
    collision_criterion,
    combine_cpe,
    log_survival,
    poe,
    worst_case_criterion,
    worst_case_position,
)

CAPS = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.05]])  # a vertical link at the origin


@pytest.mark.parametrize(
    ("l_nominal", "l_worst", "observed", "expected"),
    [
        (1, 1, 0, 1.0),  # collides, not observed: certain
        (1, 0, 0, 1.0),
        (1, 1, 1, 0.3),  # collides, observed: 1 − u
        (1, 0, 1, 0.3),
        (0, 1, 0, 0.3),  # only the worst case collides, unobserved: 1 − u
        (0, 1, 1, 0.0),  # ... observed: 0
        (0, 0, 0, 0.0),  # no collision either way
        (0, 0, 1, 0.0),
    ],
)
def test_poe_truth_table(l_nominal, l_worst, observed, expected):
    assert poe(l_nominal, l_worst, observed, 0.7) == pytest.approx(expected)


def test_collision_criterion_uses_both_radii_and_margin():
    x = np.array([[0.2, 0, 0.5], [0.12, 0, 0.5]])
    np.testing.assert_array_equal(collision_criterion(x, np.array([0.1, 0.1]), CAPS), [False, True])
    np.testing.assert_array_equal(collision_criterion(x, np.array([0.1, 0.1]), CAPS, margin=0.06), [True, True])


def test_worst_case_reduces_to_nominal_without_acceleration():
    x, v = np.array([1.0, 0, 0.5]), np.array([-0.5, 0.2, 0])
    np.testing.assert_allclose(worst_case_position(x, v, 0.8, 0.0), x + 0.8 * v)
    np.testing.assert_allclose(worst_case_position(x, v, 0.8, 5.0), x + 0.8 * v + 1.6 * v / np.linalg.norm(v))


def test_worst_case_catches_an_accelerating_approach():
    x, v = np.array([[1.0, 0, 0.5]]), np.array([[-0.5, 0, 0]])
    r = np.array([0.1])
    t = 0.5
    assert not collision_criterion(x + v * t, r, CAPS)[0]  # nominal at x = 0.75
    assert worst_case_criterion(x, v, t, 5.0, r, CAPS)[0]  # worst case at 1 − 0.25 − 0.625 = 0.125 < 0.15
    assert not worst_case_criterion(x, v, t, 0.0, r, CAPS)[0]


def test_swept_criterion_catches_a_pass_through_between_samples():
    x, v, r = np.array([[1.0, 0, 0.5]]), np.array([[-0.5, 0, 0]]), np.array([0.1])
    # at 0.6 s the worst case is at x = −0.2, already past the link: only the swept test sees the crossing
    assert not worst_case_criterion(x, v, 0.6, 5.0, r, CAPS)[0]
    assert worst_case_criterion(x, v, 0.6, 5.0, r, CAPS, t_prev=0.5)[0]
    assert collision_criterion(np.array([-0.5, 0, 0.5]), 0.1, CAPS, x_prev=np.array([0.5, 0, 0.5]))


def test_worst_case_at_rest_heads_for_the_arm():
    x, v, r = np.array([[0.5, 0, 0.5]]), np.zeros((1, 3)), np.array([0.1])
    assert not worst_case_criterion(x, v, 0.4, 2.0, r, CAPS)[0]  # clearance 0.45 − 0.16 = 0.29 > 0.1
    assert worst_case_criterion(x, v, 0.7, 2.0, r, CAPS)[0]  # 0.45 − 0.49 < 0.1


def test_combination_over_independent_sces():
    assert combine_cpe(np.array([0.5, 0.5])) == pytest.approx(0.75)
    assert combine_cpe(np.array([0.0, 0.2, 0.1])) == pytest.approx(1 - 0.8 * 0.9)
    assert combine_cpe(np.zeros((2, 0)), axis=-1).tolist() == [0.0, 0.0]


def test_log_survival_clips_certain_collisions():
    assert log_survival(np.array([1.0]), eps=1e-6)[0] == pytest.approx(np.log(1e-6))
    assert log_survival(np.array([0.0]))[0] == 0.0
    assert log_survival(np.array([0.5]))[0] == pytest.approx(np.log(0.5))

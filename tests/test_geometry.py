import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from cease_model.geometry import (
    angle_between,
    point_segment_distance,
    ray_capsule_distance,
    rodrigues_rotate,
    segment_segment_distance,
)

vec = arrays(np.float64, 3, elements=st.floats(-2, 2))


def test_rodrigues_quarter_turn_about_z():
    o = rodrigues_rotate(np.array([1.0, 0, 0]), np.array([0, 0, np.pi / 2]), 1.0)
    np.testing.assert_allclose(o, [0, 1, 0], atol=1e-12)


def test_rodrigues_zero_rate_is_identity():
    o = np.array([0.3, -0.2, 0.9])
    np.testing.assert_allclose(rodrigues_rotate(o, np.zeros(3), 0.5), o)


@given(vec, vec, st.floats(0, 2))
def test_rodrigues_matches_rotation_matrix(o, w, t):
    from scipy.spatial.transform import Rotation

    expected = Rotation.from_rotvec(w * t).apply(o)
    np.testing.assert_allclose(rodrigues_rotate(o, w, t), expected, atol=1e-9)


def test_angle_between_known_values():
    assert np.isclose(angle_between(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])), np.pi / 2)
    assert np.isclose(angle_between(np.array([1.0, 0, 0]), np.array([-2.0, 0, 0])), np.pi)


def _brute_segment_distance(p0, p1, q0, q1, n=400):
    s = np.linspace(0, 1, n)[:, None]
    a = p0 + s * (p1 - p0)
    b = q0 + s * (q1 - q0)
    return np.min(np.linalg.norm(a[:, None] - b[None], axis=-1))


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, vec)
def test_segment_distance_matches_brute_force(p0, p1, q0, q1):
    d = segment_segment_distance(p0, p1, q0, q1)
    brute = _brute_segment_distance(p0, p1, q0, q1)
    assert d <= brute + 1e-6  # degenerate (sub-micrometre) segments are treated as points
    assert brute - d < 0.02  # sampling resolution of the brute force


def test_segment_distance_degenerate_and_parallel():
    z = np.zeros(3)
    assert np.isclose(segment_segment_distance(z, z, np.array([0, 1.0, 0]), np.array([0, 1.0, 0])), 1.0)
    d = segment_segment_distance(z, np.array([1.0, 0, 0]), np.array([0.5, 0.3, 0]), np.array([2.0, 0.3, 0]))
    assert np.isclose(d, 0.3)
    # second segment a point beside the middle of the first
    d = segment_segment_distance(z, np.array([2.0, 0, 0]), np.array([1.0, 0.4, 0]), np.array([1.0, 0.4, 0]))
    assert np.isclose(d, 0.4)


def test_point_segment_distance_clamps_to_ends():
    d, c = point_segment_distance(np.array([2.0, 1.0, 0]), np.zeros(3), np.array([1.0, 0, 0]))
    assert np.isclose(d, np.sqrt(2))
    np.testing.assert_allclose(c, [1, 0, 0])


def test_ray_capsule_body_caps_and_miss():
    cap = np.array([[0.0, 0, -0.5, 0, 0, 0.5, 0.1]])  # vertical capsule at the origin, radius 0.1
    o = np.array([-1.0, 0, 0])
    assert np.isclose(ray_capsule_distance(o, np.array([1.0, 0, 0]), cap), 0.9)
    # hits the top cap from above
    assert np.isclose(ray_capsule_distance(np.array([0, 0, 2.0]), np.array([0, 0, -1.0]), cap), 1.4)
    # misses
    assert np.isinf(ray_capsule_distance(o, np.array([0, 1.0, 0]), cap))
    # behind the origin does not count
    assert np.isinf(ray_capsule_distance(o, np.array([-1.0, 0, 0]), cap))


@settings(max_examples=60, deadline=None)
@given(vec, vec, vec, st.floats(0.05, 0.5))
def test_ray_capsule_matches_marching(origin, target, a, r):
    b = a + np.array([0.3, 0.1, -0.2])
    cap = np.concatenate([a, b, [r]])[None]
    direction = target - origin
    if np.linalg.norm(direction) < 1e-3:
        return
    direction = direction / np.linalg.norm(direction)
    if segment_segment_distance(origin, origin, a, b) <= r:
        return  # origin inside the capsule
    t = np.linspace(0, 6, 6001)
    pts = origin + t[:, None] * direction
    dist, _ = point_segment_distance(pts, a, b)
    inside = np.flatnonzero(dist <= r)
    hit = ray_capsule_distance(origin, direction, cap)
    if len(inside) == 0:
        assert hit > 6 - 1e-3 or np.isinf(hit) or hit >= t[-1]
    else:
        assert abs(hit - t[inside[0]]) < 2e-3

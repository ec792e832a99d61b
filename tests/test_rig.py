import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cease_model.cell import default_rigs
from cease_model.rig import RigGeometry, ray_occluded

RIG = RigGeometry(position=np.array([0.0, 0.45, 0.3]))


def test_camera_axes_at_zero_pan_and_tilt():
    rot, centre = RIG.camera_pose(np.zeros(2))
    np.testing.assert_allclose(rot, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(centre, RIG.position)


def test_pan_turns_left_and_positive_tilt_looks_down():
    np.testing.assert_allclose(RIG.direction(np.array([np.pi / 2, 0])), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(RIG.direction(np.array([0, np.pi / 2])), [0, 0, -1], atol=1e-12)
    d = RIG.direction(np.array([0, np.deg2rad(30)]))
    np.testing.assert_allclose(d, [np.cos(np.deg2rad(30)), 0, -0.5], atol=1e-12)


def test_camera_offset_rotates_with_the_head():
    rig = RigGeometry(position=np.zeros(3), camera_offset=np.array([0.02, 0.0, 0.03]))
    _, centre = rig.camera_pose(np.array([np.pi / 2, 0.0]))
    np.testing.assert_allclose(centre, [0.0, 0.02, 0.03], atol=1e-12)


def test_yaw_rotates_the_base():
    rig = RigGeometry(position=np.zeros(3), yaw=np.pi / 2)
    np.testing.assert_allclose(rig.direction(np.zeros(2)), [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rig.aim(np.array([0.0, 2.0, 0.0])), [0.0, 0.0], atol=1e-12)


@given(st.floats(-2.5, 2.5), st.floats(-1.0, 1.3))
def test_aim_inverts_direction(pan, tilt):
    rig = default_rigs()[0]
    s = np.array([pan, tilt])
    point = rig.position + 1.7 * rig.direction(s)
    np.testing.assert_allclose(rig.aim(point), s, atol=1e-9)


def test_aim_clips_to_servo_limits():
    rig = default_rigs()[0]
    s = rig.aim(rig.position + np.array([-1.0, 0.0, 0.0]))  # straight behind: pan 180° beyond ±150°
    assert np.isclose(abs(s[0]), np.deg2rad(150))
    s = rig.aim(rig.position + np.array([0.0, 0.0, 1.0]))  # straight up: tilt −90° beyond −60°
    assert np.isclose(s[1], np.deg2rad(-60))


def test_frustum_edges_and_range():
    x = 1.0
    half_h, half_v = np.tan(RIG.fov_h / 2), np.tan(RIG.fov_v / 2)
    s = np.zeros(2)
    pts = RIG.position + np.array(
        [
            [x, 0.99 * half_h * x, 0],  # inside near the horizontal edge
            [x, 1.01 * half_h * x, 0],  # just outside horizontally
            [x, 0, -0.99 * half_v * x],  # inside near the lower edge
            [x, 0, 1.01 * half_v * x],  # just outside vertically
            [0.05, 0, 0],  # nearer than the minimum range
            [3.5, 0, 0],  # beyond the maximum range
            [-1.0, 0, 0],  # behind
        ]
    )
    np.testing.assert_array_equal(RIG.in_frustum(s, pts), [True, False, True, False, False, False, False])


def test_frustum_broadcasts_states_over_point_sets():
    states = np.array([[0.0, 0.0], [np.pi, 0.0]])
    pts = RIG.position + np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    np.testing.assert_array_equal(RIG.in_frustum(states[:, None, :][:, 0], pts[None]), [[True, False], [False, True]])


def test_occlusion_by_a_capsule_on_the_sight_line():
    caps = np.array([[0.5, -0.2, 0.0, 0.5, 0.2, 0.0, 0.05]])  # a bar across the x axis at x = 0.5
    o = np.zeros(3)
    pts = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.2], [0.3, 0.0, 0.0]])
    np.testing.assert_array_equal(ray_occluded(np.broadcast_to(o, pts.shape), pts, caps), [True, False, False])


def test_bad_input_names_the_field():
    with pytest.raises(ValueError, match="vision_state.*tilt .* outside servo limits"):
        default_rigs()[0].check_states(np.array([0.0, 1.5]))
    with pytest.raises(ValueError, match="vision_state: non-finite"):
        RIG.check_states(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="rig.position: non-finite"):
        RigGeometry(position=np.array([0.0, np.inf, 0.0]))
    with pytest.raises(ValueError, match="rig.near"):
        RigGeometry(position=np.zeros(3), near=4.0)
    with pytest.raises(ValueError, match="rig.pan_limits"):
        RigGeometry(position=np.zeros(3), pan_limits=(1.0, -1.0))

import numpy as np

from cease_model.candidates import ServoLimits, aim_points, candidate_targets, distinct_aims, servo_follow
from cease_model.cell import default_rigs


def test_aim_points_cover_the_three_actions():
    tcp = np.linspace([0.5, 0, 0.3], [0.5, 0.5, 0.3], 11)
    sce_x, sce_v = np.array([[1.0, 0, 1.0]]), np.array([[0.0, 1.0, 0.0]])
    pot = np.array([[0.2, 0.8, 0.3], [0.3, -0.8, 0.3]])
    points, kind = aim_points(tcp, sce_x, sce_v, pot, horizon=1.0)
    np.testing.assert_array_equal(kind, [0, 0, 0, 1, 1, 2, 2])
    np.testing.assert_allclose(points[:3], tcp[[0, 5, 10]])
    np.testing.assert_allclose(points[4], [1.0, 0.5, 1.0])  # the SCE predicted at mid-horizon


def test_distinct_aims_drop_near_duplicates_in_order():
    rig = default_rigs()[0]
    pts = rig.position + np.array([[1.0, 0, 0], [1.0, 0.01, 0], [0, 1.0, 0], [1.0, -0.5, 0]])
    aims = distinct_aims(rig, pts, max_aims=2, min_angle=np.deg2rad(6))
    np.testing.assert_allclose(aims, rig.aim(pts[[0, 2]]))


def test_candidate_families():
    rig = default_rigs()[0]
    n = 10
    pts = rig.position + np.array([[1.0, 0, 0], [0, 1.0, 0], [1.0, 1.0, 1.0]])
    tracks = rig.position + np.linspace([1.0, -0.5, 0], [1.0, 0.5, 0], n)[None]
    current = np.array([0.1, 0.2])
    t = candidate_targets(rig, current, pts, tracks, n)
    assert t.shape == (1 + 3 + 3 + 1, n, 2)  # hold, three go-and-dwell, three A-then-B pairs, one track
    np.testing.assert_allclose(t[0], np.broadcast_to(current, (n, 2)))
    np.testing.assert_allclose(t[4, : n // 2], np.broadcast_to(rig.aim(pts[0]), (n // 2, 2)))
    np.testing.assert_allclose(t[4, n // 2 :], np.broadcast_to(rig.aim(pts[1]), (n // 2, 2)))
    np.testing.assert_allclose(t[-1], rig.aim(tracks[0]))


def test_servo_follow_reaches_a_far_target_at_speed_and_stops():
    limits = ServoLimits(speed=np.deg2rad(180), accel=np.deg2rad(1500))
    lo, hi = np.array([-3.0, -1.0]), np.array([3.0, 1.4])
    traj = servo_follow(np.zeros(2), np.full((1, 30, 2), [2.0, 0.0]), 0.05, limits, lo, hi)[0]
    vel = np.diff(traj[:, 0]) / 0.05
    assert np.isclose(vel.max(), limits.speed)
    assert np.isclose(traj[-1, 0], 2.0) and np.isclose(traj[-1, 1], 0.0)
    # a target beyond the range stops at the limit without overshoot
    traj = servo_follow(np.zeros(2), np.full((1, 30, 2), [0.0, 3.0]), 0.05, limits, lo, hi)[0]
    assert traj[:, 1].max() <= 1.4 and np.isclose(traj[-1, 1], 1.4)

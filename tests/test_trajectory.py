import numpy as np
import pytest

from cease_model.trajectory import (
    JointLimits,
    SampledTrajectory,
    brake_along,
    hold,
    joined,
    min_jerk_segment,
    time_parameterize,
    within_limits,
)

LIMITS = JointLimits(np.full(6, 1.5), np.full(6, 4.0))


def test_min_jerk_segment_keeps_the_schedule_and_the_limits():
    q0, q1 = np.zeros(6), np.array([1.0, -0.5, 0.2, 0, 0, 0])
    slow = min_jerk_segment(q0, q1, 3.0, LIMITS, 1.0)
    assert slow.t0 == 1.0 and slow.end == pytest.approx(4.0)
    np.testing.assert_allclose(slow.q[[0, -1]], [q0, q1])
    assert within_limits(slow, LIMITS, 1.0)
    fast = min_jerk_segment(q0, q1, 0.1, LIMITS, 0.0)  # too fast for the limits: stretched
    assert fast.end > 1.0 and within_limits(fast, LIMITS, 1.0)
    dwell = min_jerk_segment(q0, q0, 2.0, LIMITS, 0.0)
    assert dwell.end == pytest.approx(2.0) and np.ptp(dwell.q) == 0


@pytest.mark.parametrize("seed", range(4))
def test_time_parameterisation_respects_the_limits_and_the_path(seed):
    rng = np.random.default_rng(seed)
    path = np.cumsum(rng.uniform(-0.6, 0.6, (4, 6)), axis=0)
    traj = time_parameterize(path, LIMITS, 2.0)
    assert within_limits(traj, LIMITS, 1.0)
    np.testing.assert_allclose(traj.q[0], path[0], atol=1e-6)
    np.testing.assert_allclose(traj.q[-1], path[-1], atol=1e-9)
    v = np.diff(traj.q, axis=0) / traj.dt
    assert np.abs(v[0]).max() < 0.1 and np.abs(v[-1]).max() < 0.2  # from rest, to rest
    # it is time-optimal-ish: some joint runs near its speed limit somewhere
    assert np.abs(v).max() > 0.8 * LIMITS.velocity[0]


def test_brake_along_stops_on_the_path_within_the_acceleration_limit():
    line = SampledTrajectory(0.0, 0.01, np.linspace(0, 1, 201)[:, None] * np.ones(6))  # 0.5 rad/s
    brake = brake_along(line, 0.5, LIMITS)
    assert brake.t0 == 0.5
    v = np.diff(brake.q, axis=0) / brake.dt
    a = np.diff(v, axis=0) / brake.dt
    assert np.abs(a).max() <= LIMITS.acceleration[0] * 1.01
    assert np.abs(v[-1]).max() < 0.05
    stop = brake.goal
    assert 0.25 <= stop[0] <= 0.25 + 0.5**2 / (2 * 4.0) + 1e-3  # v² / 2a beyond where it was
    np.testing.assert_allclose(stop, stop[0])  # still on the path


def test_then_joins_only_continuous_trajectories():
    a = SampledTrajectory(0.0, 0.01, np.zeros((11, 6)))
    b = SampledTrajectory(0.1, 0.01, np.zeros((5, 6)))
    assert len(a.then(b).q) == 15
    with pytest.raises(ValueError, match="tail"):
        a.then(SampledTrajectory(0.1, 0.01, np.ones((5, 6))))


def test_a_trajectory_starting_off_the_arm_is_joined_within_half_the_limits():
    traj = min_jerk_segment(np.zeros(6), np.full(6, 0.5), 1.0, LIMITS, t0=2.0)
    gap = np.array([0.03, -0.05, 0.0, 0.0, 0.01, 0.0])
    out = joined(traj, gap, 2.0, LIMITS)
    np.testing.assert_allclose(out(1.5)[0], traj(2.0)[0] + gap)  # before and at the join: where the arm is
    np.testing.assert_allclose(out(2.0)[0], gap, atol=1e-12)
    np.testing.assert_allclose(out(3.5)[0], traj(3.5)[0])  # the gap faded out
    assert out.t0 == traj.t0
    offset = out.q[: len(traj.q)] - traj.q
    v = np.diff(offset, axis=0) / traj.dt
    a = np.diff(v, axis=0) / traj.dt
    assert np.abs(v).max() <= 0.5 * 1.5 * 1.01 and np.abs(a).max() <= 0.5 * 4.0 * 1.05
    late = joined(hold(np.zeros(6), 0.0), gap, 6e4, LIMITS)  # a hold from long ago: from t on, a few samples
    assert late.t0 == pytest.approx(6e4) and len(late.q) < 60
    np.testing.assert_allclose(late(6e4)[0], gap)
    np.testing.assert_allclose(late.goal, np.zeros(6))


def test_a_brake_from_a_crawl_at_a_trajectorys_end_stays_at_its_end():
    """Training scene 1666: the planner braked along a segment 3 ms before its end, the arm crawling at its last
    sample's speed — the brake's T far below a step, and τ − τ²/2T at the step's end ran 1.7 s of path time back,
    to the segment's start (1 rad away; the driver refused it). Never back along the path, never past T / 2."""
    seg = min_jerk_segment(np.full(6, 0.559), np.full(6, -0.45), 1.6924, LIMITS, t0=8.51)
    t = seg.end - 0.0026
    brake = brake_along(seg, t, LIMITS)
    np.testing.assert_allclose(brake.q[0], seg(t)[0])
    assert np.abs(brake.goal - seg.goal).max() <= np.abs(seg(t)[0] - seg.goal).max() + 1e-12
    line = SampledTrajectory(0.0, 0.01, np.linspace(0, 1, 201)[:, None] * np.ones(6))
    for speed_at in (0.5, 0.503, 0.517):
        q = brake_along(line, speed_at, LIMITS).q[:, 0]
        assert np.all(np.diff(q) >= -1e-12)  # forward only


def test_a_vanishing_path_is_timed_as_a_minimum_jerk_step():
    """Evaluation scene 14467 (TCP): a replan from 2 nrad short of the goal — TOPP-RA found the spline over it not
    controllable, the planner's check failed nine times running. Now a step from end to end within the limits."""
    path = np.array(
        [[0.6397999999996709, 0.9748999998122141, -0.9957000012730601, 0.02080000146084628, -1.5700000000000003, 0.0],
         [0.6398, 0.9749, -0.9957, 0.0208, -1.57, 0.0]]
    )  # fmt: skip
    traj = time_parameterize(path, LIMITS, 3.0)
    np.testing.assert_array_equal(traj.q[0], path[0])
    np.testing.assert_array_equal(traj.goal, path[1])
    assert traj.t0 == 3.0 and within_limits(traj, LIMITS)

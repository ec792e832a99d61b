"""The tracker's gated Kalman update with manoeuvre detection: off, it is the constant-velocity predict and update;
a measurement beyond the gate is refused; one beyond the manoeuvre's d² makes the next predictions grow at the
manoeuvre's acceleration for its hold, so a hand that sets off is followed sooner, and a still one as before."""

import numpy as np

from cease_model.tracking import kf_predict, kf_update, new_track, track_update

R = 0.03**2 * np.eye(3)
DT = 1 / 30
ON = (7.81, 10.0, 0.3)  # χ²(3) at 95 %, a reaching hand's 10 m/s², for 0.3 s


def _still():
    """A track at rest at the origin after 30 measurements there, 30 Hz (its velocity well known to be 0)."""
    s = new_track(np.zeros(3), R, 0.0, 0.5)
    for k in range(1, 31):
        s = track_update(s, np.zeros(3), R, k * DT, 2.0, 16.27)
    return s


def test_off_it_is_predict_then_update_and_the_gate_refuses():
    s = _still()
    z = np.array([0.05, 0.0, 0.0])
    want = kf_update(*kf_predict(s.mean, s.cov, (s.stamp + DT) - s.stamp, 2.0), z, R)
    got = track_update(s, z, R, s.stamp + DT, 2.0, 16.27)
    assert np.array_equal(got.mean, want[0]) and np.array_equal(got.cov, want[1])  # bit for bit
    assert got.manoeuvring_until == -np.inf and got.stamp == got.last_seen == s.stamp + DT
    assert track_update(s, np.array([1.0, 0, 0]), R, s.stamp + DT, 2.0, 16.27) is None
    older = track_update(s, z, R, s.stamp - DT, 2.0, 16.27)  # a frame older than the last update: fused at it
    assert older.stamp == s.stamp


def _follow(manoeuvre) -> list[float]:
    """The track's position error behind a hand that sets off at 2 m/s from rest (measured exactly, 30 Hz)."""
    s, errors = _still(), []
    for k in range(1, 10):
        t = s.stamp + DT
        hand = np.array([k * DT * 2.0, 0.0, 0.0])
        s = track_update(s, hand, R, t, 2.0, 16.27, manoeuvre)
        errors.append(float(hand[0] - s.mean[0]))
    return errors


def test_a_hand_that_sets_off_is_followed_sooner_a_still_one_as_before():
    plain, adapted = _follow((0.0, 0.0, 0.0)), _follow(ON)
    assert abs(adapted[-1]) < 0.3 * plain[-1] and max(adapted) <= max(plain)  # 0.3 s on, it lags the hand less
    s = _still()
    near = track_update(s, np.array([0.01, 0, 0]), R, s.stamp + DT, 2.0, 16.27, ON)
    assert near.manoeuvring_until == -np.inf  # within d²: no manoeuvre, the same update
    assert np.array_equal(near.mean, track_update(s, np.array([0.01, 0, 0]), R, s.stamp + DT, 2.0, 16.27).mean)
    jump = track_update(s, np.array([0.12, 0, 0]), R, s.stamp + DT, 2.0, 16.27, ON)
    assert jump.manoeuvring_until == s.stamp + DT + 0.3

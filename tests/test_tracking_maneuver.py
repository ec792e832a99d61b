"""The tracker's gated update with its maneuver widening (`tracking.gated_update`): the plain Kalman step when the
innovation is ordinary, a refusal past the gate, and a track that keeps up with a hand setting off."""

import numpy as np

from cease_model.tracking import gated_update, kf_predict, kf_update, new_track

GATE, MANEUVER, A_MAX, DT = 16.27, 7.81, 2.0, 1 / 30


def test_an_ordinary_innovation_is_the_plain_kalman_step_and_one_past_the_gate_is_refused():
    track = new_track(np.zeros(3), 0.03**2 * np.eye(3), 0.0, 0.5)
    r = 0.05**2 * np.eye(3)
    z = np.array([0.02, -0.01, 0.0])
    for maneuver in (0.0, MANEUVER):
        mean, cov = gated_update(track.mean, track.cov, DT, A_MAX, z, r, GATE, maneuver)
        expected = kf_update(*kf_predict(track.mean, track.cov, DT, A_MAX), z, r)
        np.testing.assert_allclose(mean, expected[0])
        np.testing.assert_allclose(cov, expected[1])
    assert gated_update(track.mean, track.cov, DT, A_MAX, np.array([1.0, 0, 0]), r, GATE, MANEUVER) is None


def test_a_surprising_innovation_within_the_gate_widens_the_track_so_the_next_ones_pull_harder():
    track = new_track(np.zeros(3), 0.03**2 * np.eye(3), 0.0, 0.5)
    r = 0.05**2 * np.eye(3)
    z1, z2 = np.array([0.2, 0.0, 0.0]), np.array([0.3, 0.0, 0.0])  # NIS ≈ 10.9: past the threshold, in the gate
    plain = gated_update(track.mean, track.cov, DT, A_MAX, z1, r, GATE, 0.0)
    widened = gated_update(track.mean, track.cov, DT, A_MAX, z1, r, GATE, MANEUVER)
    assert widened[1][3, 3] > 1.2 * plain[1][3, 3]  # the velocity is less certain (the same step's gain is not)
    plain = gated_update(*plain, DT, A_MAX, z2, r, GATE, 0.0)
    widened = gated_update(*widened, DT, A_MAX, z2, r, GATE, MANEUVER)
    assert widened[0][0] > plain[0][0] and widened[0][3] > plain[0][3] + 0.05  # velocity 1.21 → 1.30 m/s


def _track(maneuver: float, seed: int) -> np.ndarray:
    """Errors of a track of a hand still for 0.5 s, then setting off at 10 m/s² to 2 m/s (measured at 30 Hz, 5 cm
    noise); a refused measurement leaves the prediction."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 1.2, DT)
    moving = np.clip(t - 0.5, 0.0, None)
    x = np.where(moving < 0.2, 5.0 * moving**2, 0.2 + 2.0 * (moving - 0.2))  # 10 m/s² for 0.2 s, then 2 m/s
    r = 0.05**2 * np.eye(3)
    track = new_track(np.zeros(3), r, 0.0, 0.5)
    mean, cov, stamp, errors = track.mean, track.cov, 0.0, []
    for ti, xi in zip(t[1:], x[1:], strict=True):
        z = np.array([xi, 0.0, 0.0]) + rng.normal(0.0, 0.05, 3)
        fused = gated_update(mean, cov, ti - stamp, A_MAX, z, r, GATE, maneuver)
        if fused is not None:
            mean, cov, stamp = *fused, ti
        errors.append(abs(kf_predict(mean, cov, ti - stamp, A_MAX)[0][0] - xi))
    return np.array(errors), t[1:] >= 0.5


def test_the_track_keeps_up_with_a_hand_setting_off_and_stays_as_good_while_it_is_still():
    lag_plain, lag_widened, still_plain, still_widened = [], [], [], []
    for seed in range(20):
        plain, moving = _track(0.0, seed)
        widened, _ = _track(MANEUVER, seed)
        lag_plain.append(plain[moving].max())
        lag_widened.append(widened[moving].max())
        still_plain.append(np.sqrt(np.mean(plain[~moving] ** 2)))
        still_widened.append(np.sqrt(np.mean(widened[~moving] ** 2)))
    # measured: the worst lag's median 0.135 → 0.117 m (20 seeds), the still error unchanged (0.025 m)
    assert np.median(lag_widened) < 0.9 * np.median(lag_plain), (np.median(lag_plain), np.median(lag_widened))
    assert np.all(np.array(lag_widened) <= np.array(lag_plain) + 0.01)
    assert np.median(still_widened) < 1.05 * np.median(still_plain), (np.median(still_plain), np.median(still_widened))

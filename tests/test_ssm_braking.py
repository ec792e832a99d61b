"""How fast the arm may slow along its path: the driver's speed scale with every joint's acceleration ``k' q' + k² q''``
within its limit, and a protective stop's brake — a path accelerating at its limit is slowed at once (its own
acceleration turned into braking)."""

import numpy as np
import pytest
from ssm_scenes import ARM, GOAL, LIMITS, START, following, sces_message

from cease_model.ssm import SsmParams
from cease_model.trajectory import brake_along, scale_rate_bounds, time_parameterize
from services.arm_driver.service import ArmDriverParams

A = np.full(2, 4.0)


@pytest.mark.parametrize(
    ("speed", "curve", "k", "bounds"),
    [
        ([1.0, 0.5], [3.6, 0.0], 1.0, (-7.6, 0.4)),  # accelerating at 0.9 of the limit: braking at up to 1.9 a / q'
        ([-1.0, 0.5], [-3.6, 0.0], 1.0, (-7.6, 0.4)),  # the same, the other way round
        ([1.0, 0.5], [3.6, 0.0], 0.5, (-4.9, 3.1)),  # at half speed the path's acceleration is a quarter
        ([1.0, 0.5], [0.0, 0.0], 1.0, (-4.0, 4.0)),  # cruising: ± a / q' of the fastest joint
        ([1.0, 0.5], [-3.6, 0.0], 1.0, (-0.4, 7.6)),  # already braking: only what is left spare
        ([0.0, 0.0], [3.0, 0.0], 1.0, (-np.inf, np.inf)),  # at rest on the path
        ([0.5, 0.0], [-4.4, 0.0], 1.0, (0.0, 16.8)),  # the path brakes past the limit: never sped up for it
        ([1.0, 1.0], [5.0, -5.0], 1.0, (0.0, 0.0)),  # no rate keeps both joints within the limits: keep k
    ],
)
def test_scale_rate_bounds_keep_every_joints_acceleration_within_its_limit(speed, curve, k, bounds):
    speed, curve = np.array(speed), np.array(curve)
    lo, hi = scale_rate_bounds(speed, curve, k, A)
    assert (lo, hi) == pytest.approx(bounds)
    if np.isfinite(lo) and lo < 0.0 < hi and np.all(np.abs(k * k * curve) <= A):
        for rate in (lo, hi):
            assert np.all(np.abs(rate * speed + k * k * curve) <= A + 1e-9)


def test_a_part_arriving_while_the_arm_speeds_up_slows_it_at_once():
    """A trajectory timed by TOPP-RA accelerates at the joints' limit; a hand appears 0.3 m above the tool 0.15 s
    into it. The scale falls as fast as braking at the limit allows, not only by the little acceleration the path
    leaves spare: the arm is slower 0.05 s later, its joints braking within their limit (15 % over at a step: a path
    sampled every 10 ms, followed at a fraction of its speed, changes speed where path time crosses a sample; 12 %
    seen), and the scale stays within [0, 1]."""
    traj = time_parameterize(np.stack([START, GOAL]), LIMITS, 0.2)
    bus, driver, tracker = following(ArmDriverParams(ssm=SsmParams()), traj)

    def hand() -> None:
        if driver.node.now() >= 0.35:
            x = ARM.tcp_positions(driver.backend.reading().q)[0] + [0.0, 0.0, 0.3]
            tracker.publish("sces", "cease/sces/v1", sces_message(x[None]))

    bus.every(0.01, hand)
    speeds: list[tuple[float, float, np.ndarray]] = []
    bus.every(0.01, lambda: speeds.append((driver.node.now(), driver.k, driver.backend.reading().qd)))
    bus.run_until(0.6)
    t = np.array([s[0] for s in speeds])
    k, qd = np.array([s[1] for s in speeds]), np.array([s[2] for s in speeds])
    fastest = np.abs(qd).max(axis=1)
    at = int(np.searchsorted(t, 0.36))
    assert fastest[at] > 0.3 and k[at - 2] == 1.0  # moving, and not slowed before the hand came
    assert fastest[at + 5] < fastest[at] and k[at + 5] < 0.8  # slower within 0.05 s (the old bound: k 0.97)
    assert np.abs(np.diff(qd[at - 1 :], axis=0)).max() / 0.01 <= LIMITS.acceleration.max() * 1.15
    assert k.min() >= 0.0 and k.max() <= 1.0


@pytest.mark.parametrize(("t", "longest"), [(0.15, 0.3), (0.3, 0.4), (0.9, 0.4)])
def test_a_protective_stop_while_the_path_speeds_up_brakes_at_the_limit(t, longest):
    """A brake from 0.5 and 1.1 rad/s while TOPP-RA's trajectory accelerates at 0.9 a takes 0.26 and 0.36 s (0.10
    and 0.23 rad), where the brake that kept the path's acceleration out of its budget took 0.53 and 1.07 s (0.26 and
    0.73 rad); from cruising at 1.4 rad/s |q̇| / a, 0.36 s, as before; within the limit (10 % at a step)."""
    traj = time_parameterize(np.stack([START, GOAL]), LIMITS, 0.0)
    brake = brake_along(traj, t, LIMITS)
    v = np.diff(brake.q, axis=0) / brake.dt
    assert brake.end - brake.t0 <= longest and np.abs(v[-1]).max() < 0.05
    assert np.abs(np.diff(v, axis=0)).max() / brake.dt <= LIMITS.acceleration.max() * 1.1

"""SSM's scale from the stopping time at the speed it allows (``ssm_directed.StopTime``, ``consistent_scale``): the
largest scale eq. 1 allows with the arm braking from that scale — not from its present speed, which made the scale
flip between 0 and 1 at the control rate beside a part the arm passes by."""

import numpy as np
import pytest
from ssm_scenes import ARM, GOAL, LIMITS, START, following, sces_message

from cease_model.ssm import SsmParams
from cease_model.ssm_directed import (
    StopTime,
    consistent_scale,
    directed_limit,
    directed_scale,
    directed_scales,
    directed_speeds,
)
from cease_model.trajectory import min_jerk_segment
from services.arm_driver.service import ArmDriverParams

P = SsmParams(directed=True, a_h=2.0, k_sigma=1.0)


def rows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, ...]:
    """``n`` rows of eq. 1's inputs: separations 0.1–1.5 m, parts still or coming at up to 1 m/s, the arm still or
    closing at up to 1.5 m/s (half of them: passing by), σ up to 5 cm and 10 cm/s."""
    v_r = rng.uniform(0.0, 1.5, n) * (rng.uniform(size=n) < 0.5)
    return rng.uniform(0.1, 1.5, n), rng.uniform(0.0, 1.0, n), v_r, rng.uniform(0, 0.05, n), rng.uniform(0, 0.1, n)


@pytest.mark.parametrize("seed", range(20))
def test_the_consistent_scale_is_the_largest_its_own_stopping_time_allows(seed):
    rng = np.random.default_rng(seed)
    inputs = rows(rng, int(rng.integers(1, 6)))
    t_s = StopTime(0.05, rng.uniform(0.0, 0.05, 6), rng.uniform(0.0, 0.4, 6))
    k, row = consistent_scale(*inputs, t_s, P)
    assert 0.0 <= k <= 1.0
    assert directed_scale(*inputs, t_s(k), P) >= k  # allowed at its own stopping time
    if k < 1.0:
        above = min(k + 2.0**-9, 1.0)
        assert directed_scale(*inputs, t_s(above), P) < above  # and no more
        assert row >= 0 and directed_scales(*inputs, t_s(above), P)[row] < above  # the row that allows no more
    assert k >= directed_scale(*inputs, t_s(1.0), P)  # never below what braking from full speed allows


def test_the_row_reported_is_the_first_to_block():
    """Row 1 (the arm passing by) blocks from 8e-4 above the scale, row 2 (closing) from 1e-4: row 2 is the reason
    (a review's case: the deepest below the bracket's top was reported)."""
    t_s = StopTime(0.05, np.zeros(6), np.array([3.9, 2.1, 2.2, 1.7, 3.7, 0.4]))
    inputs = [np.array(a) for a in ([0.59, 0.3, 0.57], [0.1, 0.15, 0.88], [1.16, 0.0, 0.54], [0, 0.04, 0.05])]
    k, row = consistent_scale(*inputs, np.array([0.08, 0.0, 0.05]), t_s, P)
    assert k == pytest.approx(0.0459, abs=1e-3) and row == 2


def test_a_constant_stopping_time_gives_eq_1s_scale():
    inputs = rows(np.random.default_rng(0), 5)
    fixed = directed_limit(*inputs, 0.2, P)
    consistent = directed_limit(*inputs, StopTime(0.2, np.zeros(6), np.zeros(6)), P)
    assert consistent.scale == pytest.approx(fixed.scale, abs=2.0**-10) and consistent.row == fixed.row
    assert consistent.bare == fixed.bare
    assert consistent_scale(*[np.zeros(0)] * 5, StopTime(0.2, np.zeros(6), np.ones(6)), P) == (1.0, -1)


def test_no_number_allows_nothing():
    d, v_h, v_r, s_x, s_v = rows(np.random.default_rng(1), 3)
    t_s = StopTime(0.05, np.zeros(6), np.full(6, 0.2))
    assert consistent_scale(np.r_[d, np.nan], *(np.r_[a, 0.0] for a in (v_h, v_r, s_x, s_v)), t_s, P) == (0.0, 3)
    assert consistent_scale(d, v_h, v_r, s_x, s_v, StopTime(0.05, np.zeros(6), np.full(6, np.nan)), P) == (0.0, -1)


def test_the_arm_passing_by_a_part_slows_smoothly_and_within_eq_1():
    """A still part 0.35 m above the tool's path at its middle, the arm sweeping past it: the scale settles where
    eq. 1 allows the speed it brings about. Judged at every step from the arm's present speed, its motion is within
    eq. 1 (5 % for the steps of the scale's rise); the scale turns from falling to rising at most twice. Braking
    from the present speed, the scale turned 61 times, and in 23 steps the arm moved more than 5 % faster than
    eq. 1 allowed at its own speed (in 3, where it allowed no motion)."""
    x = ARM.tcp_positions(0.5 * (START + GOAL))[0] + [0.0, 0.0, 0.35]
    bus, driver, tracker = following(ArmDriverParams(ssm=P), min_jerk_segment(START, GOAL, 2.0, LIMITS, 0.2))
    bus.every(0.033, lambda: tracker.publish("sces", "cease/sces/v1", sces_message(x[None])))
    scales, judged = [], []

    def judge() -> None:
        r = driver.backend.reading()
        scales.append(driver.k)
        if np.abs(r.qd).max() > 1e-3:
            caps, ahead = ARM.capsules_at(r.q), ARM.capsules_at(r.q + r.qd * 0.01)
            d, v_h, v_r = directed_speeds(np.stack([x, x])[None], np.zeros((1, 2, 3)), caps, ahead, 0.01)
            t_s = P.onset + float(np.max(np.abs(r.qd) / LIMITS.acceleration))
            judged.append(directed_scale(d - 0.05, v_h, v_r, np.array([0.01]), np.array([0.01]), t_s, P))

    bus.every(0.01, judge)
    bus.run_until(2.5)
    dk = np.diff(scales)
    turns = (np.sign(dk[1:]) * np.sign(dk[:-1]) < 0) & (np.abs(dk[1:]) > 1e-3) & (np.abs(dk[:-1]) > 1e-3)
    assert min(scales) < 0.5 and turns.sum() <= 2
    assert min(judged) >= 0.95

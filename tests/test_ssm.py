"""Speed and separation monitoring (ISO/TS 15066 eq. 1) and the arm driver slowing for a close SCE."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from arm_helpers import sim_driver
from ssm_scenes import ABOVE, ARM, GOAL, LIMITS, START, sces_message, sweep

from cease_model.ssm import SsmParams, allowed_speed, protective_separation, separation, speed_scale
from cease_model.trajectory import min_jerk_segment
from cease_runtime.bus import Node, QoS
from cease_runtime.lockstep import LockstepTransport
from services.arm_driver.service import ArmDriver, ArmDriverParams

P = SsmParams()


def test_protective_separation_is_iso_ts_15066_eq_1():
    v_r = 0.5
    s_h, s_r, s_s = P.v_h * (P.t_r + P.t_s), v_r * P.t_r, v_r * P.t_s / 2
    assert protective_separation(v_r, P) == pytest.approx(s_h + s_r + s_s + P.c + P.z)


@pytest.mark.parametrize("v_r", [0.0, 0.3, 1.2])
def test_allowed_speed_inverts_the_separation(v_r):
    assert allowed_speed(protective_separation(v_r, P), P) == pytest.approx(v_r)
    assert allowed_speed(0.1, P) == 0.0  # closer than the human's own reach in the reaction and stop time


def test_speed_scale_and_separation():
    assert speed_scale(10.0, 1.0, P) == 1.0 and speed_scale(0.0, 1.0, P) == 0.0
    assert speed_scale(protective_separation(0.5, P), 1.0, P) == pytest.approx(0.5)
    caps = np.array([[0.0, 0, 0, 1, 0, 0, 0.1]])
    assert separation(np.array([[0.5, 1.0, 0]]), np.array([0.2]), caps) == pytest.approx(0.7)
    assert separation(np.zeros((0, 3)), np.zeros(0), caps) == np.inf


@pytest.mark.parametrize("near", [False, True])
def test_the_driver_slows_as_an_sce_closes_in(near):
    bus = LockstepTransport()
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS, ArmDriverParams(ssm=P))
    tracker, planner = Node(bus, "t", "tracker", "main"), Node(bus, "t", "arm_planner", "main")
    hand = ARM.tcp_positions(0.5 * (START + GOAL))[0] + [0.0, 0.0, 0.45 if near else 3.0]
    sces = {"ids": np.zeros(1, np.int32), **{k: np.zeros((1, 3)) for k in "ovw"}, "x": hand[None]}
    sces |= {"cov": np.zeros((1, 4, 3, 3)), "u": np.ones(1), "radius": np.full(1, 0.05), "cpe": np.zeros(1)}
    sces |= {"cpe_total": 0.0, "frame_stamp_ns": 0}
    bus.every(0.1, lambda: tracker.publish("sces", "cease/sces/v1", sces))
    traj = min_jerk_segment(START, GOAL, 2.0, LIMITS, 0.2)
    body = {"id": 1, "kind": "original", "segment": 0, "t0_ns": 200_000_000, "dt": traj.dt, "q": traj.q}
    bus.at(200_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    scales, speeds = [], []
    bus.every(0.05, lambda: scales.append(driver.k))
    bus.every(0.01, lambda: speeds.append(driver.backend.reading().qd))
    bus.run_until(2.2)
    if near:
        assert min(scales) < 0.9 and driver.backend.reading().path_time < 2.1  # held back behind the clock
    else:
        assert min(scales) == 1.0 and driver.backend.reading().path_time == pytest.approx(2.2, abs=0.011)
    assert np.all(np.diff(scales) <= P.rate * 0.05 + 1e-9)  # the scale rises at the rate
    assert np.abs(np.diff(speeds, axis=0)).max() / 0.01 <= 4.0 * 1.05  # and no joint accelerates past its limit


def test_reach_distance_speeds_up_to_the_hand_speed():
    from cease_model.ssm_directed import reach_distance

    assert reach_distance(0.0, 0.4, 5.0, 2.0) == pytest.approx(0.5 * 5.0 * 0.4**2)  # 2 m/s only at the end
    assert reach_distance(0.0, 1.0, 5.0, 2.0) == pytest.approx(0.4 + 2.0 * 0.6)  # 0.4 s to 2 m/s, then steady
    assert reach_distance(2.5, 0.4, 5.0, 2.0) == pytest.approx(1.0)  # already faster than the cap: steady


def test_directed_speeds_are_the_closing_rates():
    from cease_model.ssm_directed import directed_speeds

    caps = np.array([[0.0, 0, 0, 1, 0, 0, 0.1]])  # a link along x
    x = np.array([[0.5, 1.0, 0.0], [0.5, -1.0, 0.0]])
    v = np.array([[0.0, -1.0, 0.0], [0.3, -1.0, 0.0]])  # the first comes at 1 m/s, the second goes away
    moved = caps + np.array([0, 0.02, 0, 0, 0.02, 0, 0])  # the link moves 2 cm toward +y in 10 ms: 2 m/s
    d, v_h, v_r = directed_speeds(np.stack([x, x], axis=1), np.stack([v, v], axis=1), caps, moved, 0.01)
    np.testing.assert_allclose(d, [0.9, 0.9])
    np.testing.assert_allclose(v_h, [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(v_r, [2.0, 0.0], atol=1e-9)


def test_a_limb_between_two_tracked_parts_is_an_envelope_too():
    from cease_model.parts import DEFAULT_PARTS, limb_links
    from cease_model.ssm import limb_envelopes
    from cease_model.ssm_directed import directed_speeds

    links = limb_links(DEFAULT_PARTS, 2)
    assert links[:4] == ((1, 2), (2, 3), (1, 4), (4, 5)) and links[4] == (6, 7)
    # a forearm across a link: the arm's centre 0.25 m to one side, the hand's 0.25 m to the other
    ids = np.array([2, 3, 9])
    x = np.array([[0.5, 0.25, 0.0], [0.5, -0.25, 0.0], [3.0, 0.0, 0.0]])
    v = np.array([[0.0, -1.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 0.0]])
    radius, sigma = np.array([0.05, 0.05, 0.05]), np.array([0.01, 0.03, 0.02])
    seg, vel, (r, s) = limb_envelopes(ids, x, v, (radius, sigma), links)
    assert seg.shape == (4, 2, 3) and r.tolist() == [0.05] * 4 and s.tolist() == [0.01, 0.03, 0.02, 0.03]
    np.testing.assert_array_equal(seg[3], x[:2])  # RA–RH; part 9's partner (8) is not tracked: no link
    caps = np.array([[0.5, 0, -1, 0.5, 0, 1, 0.05]])  # a link along z through the forearm's middle
    d, v_h, _ = directed_speeds(seg, vel, caps, caps, 0.01)
    np.testing.assert_allclose(d - r, [0.15, 0.15, 2.4, -0.1])  # the spheres see 15 cm; the limb overlaps
    assert v_h[3] == 0.0  # sliding along itself, the limb does not close on the link


def test_the_body_is_its_torso_not_a_ball_at_its_centre():
    """A link at chest height, 0.35 m above the Body's tracked centre: the 0.16 m ball sees it clear, the upright
    segment ± 0.4 m overlaps it."""
    from cease_cell.loading import _parts
    from cease_model.parts import DEFAULT_PARTS, part_extents
    from cease_model.ssm import limb_envelopes
    from cease_model.ssm_directed import directed_speeds

    extents = part_extents(DEFAULT_PARTS, 2)
    assert extents == {1: (0.0, 0.0, 0.4), 6: (0.0, 0.0, 0.4)}  # the Body of each person, upright
    ids, x, v = np.array([1]), np.array([[0.6, 0.0, 1.0]]), np.zeros((1, 3))
    caps = np.array([[0.0, 0.0, 1.35, 1.0, 0.0, 1.35, 0.05]])  # a link across the chest
    for ext, want in ((None, 0.35 - 0.05 - 0.16), (extents, -0.05 - 0.16)):
        seg, vel, (r,) = limb_envelopes(ids, x, v, (np.array([0.16]),), (), ext)
        d, _, _ = directed_speeds(seg, vel, caps, caps, 0.01)
        assert d[0] - r[0] == pytest.approx(want)
    assert _parts({"parts": [{"name": "Body", "radius": 0.16}]})[0].extent == 0.4
    with pytest.raises(ValueError, match=r"parts\.0\.extent"):
        _parts({"parts": [{"name": "Body", "radius": 0.16, "extent": -1}]})
    with pytest.raises(ValueError, match=r"parts\.0\.length"):
        _parts({"parts": [{"name": "Body", "radius": 0.16, "length": 3.0}]})


def test_a_deploy_file_may_set_a_parts_extent_reach_and_length(tmp_path):
    """The loader's ``[[parts]]`` fields are the schema's too (before: extent and reach refused by the schema)."""
    from cease_runtime.deploy import load_deploy

    shipped = (Path(__file__).resolve().parents[1] / "deploy" / "localhost.toml").read_text()
    part = '[[parts]]\nname = "Body"\nradius = 0.16\nextent = 0.3\nreach = 0.0\nlength = {}\n'
    path = tmp_path / "localhost.toml"
    path.write_text(shipped + part.format(0.7))
    (body,) = load_deploy(path).description.parts
    assert (body.extent, body.reach, body.length) == (0.3, 0.0, 0.7)
    path.write_text(shipped + part.format(-0.1))
    with pytest.raises(ValueError, match="length"):
        load_deploy(path)


def test_directed_scale_stops_for_a_part_that_could_arrive_during_the_stop():
    from cease_model.ssm_directed import directed_scale, reach_distance

    p = replace(P, directed=True, a_h=5.0, k_sigma=2.0)
    zero = np.zeros(1)
    reach = reach_distance(0.0, p.t_r + 0.2, p.a_h, p.v_max) + p.c + p.z
    assert directed_scale(np.array([reach - 0.01]), zero, zero, zero, zero, 0.2, p) == 0.0  # even moving away: stop
    assert directed_scale(np.array([reach + 0.01]), zero, zero, zero, zero, 0.2, p) == 1.0  # not coming: no limit
    half = reach + 0.5 * (p.t_r + 0.1)  # room for the arm to come at 0.5 m/s
    assert directed_scale(np.array([half]), zero, np.ones(1), zero, zero, 0.2, p) == pytest.approx(0.5)
    assert directed_scale(np.array([half]), zero, np.ones(1), np.full(1, 0.1), zero, 0.2, p) < 0.5  # uncertain
    assert directed_scale(np.array([half]), np.ones(1), np.ones(1), zero, zero, 0.2, p) == 0.0  # coming at 1 m/s
    assert directed_scale(np.zeros(0), zero[:0], zero[:0], zero[:0], zero[:0], 0.2, p) == 1.0


def _hand_above_the_path(p: SsmParams, coming: bool) -> tuple[ArmDriver, list[float]]:
    """A driver with SSM ``p`` on a 2 s sweep under a hand 0.75–0.81 m above its path (σ 1 cm), still or coming
    down at 1.5 m/s: the driver and its speed scale every 50 ms."""
    v = np.array([[0.0, 0.0, -1.5 if coming else 0.0]])
    driver, scales, _ = sweep(ArmDriverParams(ssm=p), sces_message(ABOVE[None], v))
    return driver, scales


@pytest.mark.parametrize("coming", [False, True])
def test_directed_ssm_stops_the_arm_for_a_hand_coming_at_it(coming):
    scales = _hand_above_the_path(replace(P, directed=True), coming)[1]
    if coming:  # 1.5 m/s toward the arm 0.75 m away: the arm slows to less than half its speed
        assert min(scales) < 0.5
    else:  # a still hand 0.75 m away: the arm hardly slows (it could still start toward the arm at a_h)
        assert min(scales) > 0.8


def test_a_position_sigma_floor_widens_the_separation_of_a_track_surer_than_it_is_right():
    driver, scales = _hand_above_the_path(replace(P, directed=True, sigma_floor=0.3), False)
    assert driver.ssm.sces[4] == pytest.approx([0.3])  # σ_x 1 cm taken as 30 cm; σ_v as published
    assert driver.ssm.sces[5] == pytest.approx([0.01])
    assert min(scales) < 0.5  # the still hand that hardly slowed the arm (above) now slows it


def test_restart_held_waits_for_an_unbroken_clear_spell():
    from cease_model.ssm import restart_held

    assert restart_held(0.7, 0.4, None, 1.0, 0.5) == (0.7, None)  # moving: no hold
    assert restart_held(0.0, 0.0, 0.9, 1.0, 0.5) == (0.0, None)  # held and still blocked: the spell broken
    assert restart_held(0.7, 0.0, None, 1.0, 0.5) == (0.0, 1.0)  # held still: the spell starts
    assert restart_held(0.7, 0.0, 1.0, 1.49, 0.5) == (0.0, 1.0)
    assert restart_held(0.7, 0.0, 1.0, 1.5, 0.5) == (0.7, 1.0)  # clear for the delay: moves again
    assert restart_held(0.7, 0.0, None, 1.0, 0.0) == (0.7, 1.0)  # no delay


@pytest.mark.parametrize("delay", [0.0, 0.5])
def test_a_hand_that_flickers_away_does_not_restart_the_arm(delay):
    bus = LockstepTransport()
    p = replace(P, restart_delay=delay)
    driver = sim_driver(Node(bus, "t", "arm_driver", "main"), ARM, START, LIMITS, ArmDriverParams(ssm=p))
    tracker, planner = Node(bus, "t", "tracker", "main"), Node(bus, "t", "arm_planner", "main")
    near = ARM.tcp_positions(0.5 * (START + GOAL))[0] + [0.0, 0.0, 0.1]
    away = {(1.0, 1.2), (1.6, 9.0)}  # s: the hand's track swings off for 0.2 s, then leaves for good

    def publish() -> None:
        t = bus.now_ns() * 1e-9
        x = near + np.array([0.0, 0.0, 3.0]) * any(a <= t < b for a, b in away)
        sces = {"ids": np.zeros(1, np.int32), **{k: np.zeros((1, 3)) for k in "ovw"}, "x": x[None]}
        sces |= {"cov": np.zeros((1, 4, 3, 3)), "u": np.ones(1), "radius": np.full(1, 0.05), "cpe": np.zeros(1)}
        tracker.publish("sces", "cease/sces/v1", sces | {"cpe_total": 0.0, "frame_stamp_ns": 0})

    bus.every(0.05, publish)
    traj = min_jerk_segment(START, GOAL, 3.0, LIMITS, 0.2)
    body = {"id": 1, "kind": "original", "segment": 0, "t0_ns": 200_000_000, "dt": traj.dt, "q": traj.q}
    bus.at(200_000_000, lambda: planner.publish("trajectory", "cease/arm_trajectory/v1", body, QoS.COMMAND))
    moving = []
    bus.every(0.01, lambda: moving.append((bus.now_ns() * 1e-9, np.abs(driver.backend.reading().qd).max() > 1e-6)))
    bus.run_until(3.0)
    t, m = np.array(moving).T
    assert m[(t > 0.9) & (t < 1.6)].any() == (delay == 0)  # held through the swing only with the delay
    restart = t[(t > 1.6) & m.astype(bool)].min()
    assert restart == pytest.approx(1.6 + delay, abs=0.07)  # after the hand left, the delay


@pytest.mark.parametrize(
    "field, value, named",
    [
        ("restart_delay", -0.1, "ssm.restart_delay"),
        ("sigma_floor", -0.01, "ssm.sigma_floor"),
        ("t_r", float("nan"), "ssm.t_r"),
        ("a_h", 0.0, "ssm.a_h"),
        ("rate", -1.0, "ssm.rate"),
        ("onset", 0.0, None),
    ],
)
def test_bad_ssm_parameters_name_the_field(field, value, named):
    if named is None:  # allowed alone: T_r keeps eq. 1's divisors above 0
        assert replace(P, **{field: value}).onset == 0.0
        with pytest.raises(ValueError, match=r"ssm\.t_r \+ onset"):
            replace(P, onset=0.0, t_r=0.0)
        return
    with pytest.raises(ValueError, match=named):
        replace(P, **{field: value})

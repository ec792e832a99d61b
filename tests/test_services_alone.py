"""Tracker, scheduler and servo driver each alone on a lockstep bus, fed hand-made messages (not a whole cell)."""

import numpy as np
import pytest
from service_bench import BODY, Bench, Q, head_angles

from cease_model.parts import part_label
from cease_sim.cell import Cell
from cease_sim.scenario import load_scenario


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(load_scenario("exp1"), error_model=False)  # the perfect detector: exact measurements


def _observation(rig: str, pid: int, x, var: float) -> dict:
    return {
        "rig": rig,
        "ids": np.array([pid], np.int32),
        "positions": np.array([x], float),
        "covariances": np.array([np.eye(3) * var]),
        "pixels": np.array([100], np.int32),
        "camera_position": np.zeros(3),
        "camera_quaternion": np.array([0.0, 0.0, 0.0, 1.0]),
        "frame_stamp_ns": 0,
    }


def test_tracker_fuses_observations_and_loses_certainty_without_them(cell):
    b = Bench(cell, "tracker", "main")
    x = np.array([1.0, 0.0, 0.3])
    for k in range(5):
        obs = _observation("left", BODY, x, 1e-4)
        b.feed(0.02 + 0.033 * k, "perception", "left", "observations", "cease/observations/v1", obs)
    sces = b.published("sces", "cease/sces/v1", 1.5)
    seen = [m for m in sces if len(m.body["ids"]) and m.stamp_ns <= 0.2e9]
    late = [m for m in sces if len(m.body["ids"]) and m.stamp_ns >= 1.4e9]
    assert seen and late
    np.testing.assert_allclose(seen[-1].body["x"][0], x, atol=0.01)
    u_seen, u_late = seen[-1].body["u"][0], late[-1].body["u"][0]
    assert u_seen > 0.85 and u_late < 0.5 * u_seen  # the envelope grows while unobserved (OUE)
    b2 = Bench(cell, "tracker", "main")  # an unknown part id is rejected, not tracked
    b2.feed(0.02, "perception", "left", "observations", "cease/observations/v1", _observation("left", 999, x, 1e-4))
    b2.bus.run_until(0.05)
    assert b2.service.node.status.rejected == {"handler": 1} and not b2.service.tracks


def _late_frames_error(cell: Cell) -> float:
    """Frames of a part moving at 1 m/s reach the tracker 50 ms after capture: how far the last SCE is from the
    part at the SCE's time."""
    b = Bench(cell, "tracker", "main")
    x0, v = np.array([1.0, 0.0, 0.3]), np.array([1.0, 0.0, 0.0])
    for k in range(15):
        t = 0.1 + k / 30
        obs = _observation("left", BODY, x0 + v * t, 1e-4) | {"frame_stamp_ns": round(t * 1e9)}
        b.feed(t + 0.05, "perception", "left", "observations", "cease/observations/v1", obs)
    last = [m for m in b.published("sces", "cease/sces/v1", 0.65) if len(m.body["ids"])][-1]
    return float(np.linalg.norm(last.body["x"][0] - (x0 + v * last.stamp_ns * 1e-9)))


def test_tracker_fuses_a_late_frame_at_its_capture_time_when_told(cell):
    """With ``max_latency`` the frames are fused at their capture time and the SCE is where the part is; by default
    (0) on arrival, 5 cm behind it; a frame stamp from no clock, from the future or older than ``max_latency`` is
    fused at the message's time."""
    from services.tracker.inputs import measured_at

    capture = Cell(load_scenario("exp1"), error_model=False, tracker={"max_latency": 0.5})
    assert _late_frames_error(capture) < 0.015 and _late_frames_error(cell) > 0.035
    assert measured_at(900_000_000, 1.0, 0.5) == 0.9
    assert measured_at(0, 1.0, 0.5) == measured_at(1_100_000_000, 1.0, 0.5) == measured_at(1, 1.0, 0.5) == 1.0
    assert measured_at(900_000_000, 1.0, 0.0) == 1.0


def _scheduler_inputs(b: Bench, cell: Cell) -> dict:
    """Feed a free safe region and level-ish head angles for both rigs at 10 ms; returns SCEs of nobody."""
    grid = cell.grids["left"]
    region = {"depth": np.full(grid.size, 3.0), "reason": np.zeros(grid.size, np.uint8)}
    region["source"] = np.arange(grid.size, dtype=np.int32)
    for r in ("left", "right"):
        b.feed(0.01, "tracker", "main", f"safe_region/{r}", "cease/safe_region/v1", {"rig": r, **region})
        b.feed(0.01, "servo_driver", r, "head_angles", "cease/head_angles/v1", head_angles(r, [0.0, 0.17]))
    empty = {"ids": np.zeros(0, np.int32), **{k: np.zeros((0, 3)) for k in "xovw"}, "cov": np.zeros((0, 4, 3, 3))}
    return empty | {"u": np.zeros(0), "radius": np.zeros(0), "cpe": np.zeros(0), "cpe_total": 0.0, "frame_stamp_ns": 0}


def test_scheduler_plans_both_rigs_from_hand_made_inputs(cell):
    b = Bench(cell, "scheduler", "main")
    b.feed(0.01, "tracker", "main", "sces", "cease/sces/v1", _scheduler_inputs(b, cell))
    plan = {"t0_ns": 0, "dt": 0.1, "q": np.repeat(Q[None], 11, axis=0)}
    b.feed(0.01, "arm_driver", "main", "arm_plan", "cease/arm_plan/v1", plan)
    out = b.published("vision_trajectory/*", "cease/vision_trajectory/v1", 0.25)
    rigs = {m.body["rig"] for m in out}
    assert rigs == {"left", "right"}
    for m in out:
        g = cell.description.rig(m.body["rig"]).geometry
        g.check_states(m.body["states"])  # within the servo limits
        assert m.body["policy"] == "cease" and len(m.body["states"]) == 11


def test_tracker_publishes_when_every_rig_reported_or_after_the_coalescing_window(cell):
    b = Bench(cell, "tracker", "main")
    x = np.array([1.0, 0.0, 0.3])
    b.feed(0.205, "perception", "left", "observations", "cease/observations/v1", _observation("left", BODY, x, 1e-4))
    b.feed(0.207, "perception", "right", "observations", "cease/observations/v1", _observation("right", BODY, x, 1e-4))
    b.feed(0.405, "perception", "left", "observations", "cease/observations/v1", _observation("left", BODY, x, 1e-4))
    stamps = [round(m.stamp_ns * 1e-6, 1) for m in b.published("sces", "cease/sces/v1", 0.62)]
    # heartbeats every 0.1 s when the SCEs are ≥ 50 ms old; both rigs in at 0.207 → at once; the left rig alone at
    # 0.405 → 10 ms later (the right one's frame never came)
    assert stamps == [0.0, 100.0, 200.0, 207.0, 300.0, 400.0, 415.0, 500.0, 600.0]


def test_the_scheduler_plans_on_new_sces_at_most_at_its_rate(cell):
    b = Bench(cell, "scheduler", "main")
    empty = _scheduler_inputs(b, cell)
    b.feed(0.01, "arm_driver", "main", "arm_plan", "cease/arm_plan/v1", {"t0_ns": 0, "dt": 0.1, "q": Q[None]})
    for k in range(12):  # SCEs at 30 Hz from 0.02 s to 0.387 s
        b.feed(0.02 + k / 30, "tracker", "main", "sces", "cease/sces/v1", empty)
    out = b.published("vision_trajectory/left", "cease/vision_trajectory/v1", 0.76)
    planned = [round(m.body["t0_ns"] * 1e-6, 1) for m in out]
    # on the first SCEs, then every third (≥ 75 ms after the last plan); after they stop, the heartbeat (every
    # 50 ms) plans when 110 ms have passed
    assert planned == [20.0, 120.0, 220.0, 320.0, 450.0, 600.0, 750.0]


def test_the_servo_driver_commands_a_new_trajectory_on_arrival(cell):
    b = Bench(cell, "servo_driver", "left")
    states = np.tile([0.3, 0.1], (11, 1))
    body = {"rig": "left", "policy": "cease", "t0_ns": 13_000_000, "dt": 0.1, "states": states, "frame_stamp_ns": 0}
    b.feed(0.013, "scheduler", "main", "vision_trajectory/left", "cease/vision_trajectory/v1", body)
    b.bus.run_until(0.0131)  # between the 50 Hz cycles at 0 and 20 ms
    np.testing.assert_allclose(b.service.head.goal, [0.3, 0.1])


def test_the_tracker_gates_a_stray_measurement_but_restarts_a_lost_track(cell):
    b = Bench(cell, "tracker", "main")
    here, there = np.array([1.0, 0.0, 0.3]), np.array([1.0, 1.2, 0.3])
    for k, x in enumerate([here] * 5 + [there] + [here] * 2 + [there] * 5):
        b.feed(
            0.02 + 0.033 * k,
            "perception",
            "left",
            "observations",
            "cease/observations/v1",
            _observation("left", BODY, x, 1e-4),
        )
    b.bus.run_until(0.02 + 0.033 * 5 + 0.01)
    tracker = b.service
    np.testing.assert_allclose(tracker.tracks[BODY].mean[:3], here, atol=0.01)  # one stray: gated, kept
    assert tracker.gated == 1 and tracker.reseeded == 0
    b.bus.run_until(0.02 + 0.033 * 10 + 0.01)
    # three in a row: the track is lost, a restart there is a candidate; the track stays published meanwhile
    assert tracker.gated == 4 and tracker.reseeded == 1 and BODY in tracker.candidates
    np.testing.assert_allclose(tracker.tracks[BODY].mean[:3], here, atol=0.01)
    b.bus.run_until(0.02 + 0.033 * 12 + 0.01)
    np.testing.assert_allclose(tracker.tracks[BODY].mean[:3], there, atol=0.01)  # two more agreed: it moves there
    assert not tracker.candidates and BODY not in tracker.tentative


def test_false_detections_of_a_part_out_of_view_do_not_move_its_track(cell):
    """Three strays in a row, each somewhere else, start a candidate that never gathers agreeing measurements."""
    b = Bench(cell, "tracker", "main")
    here = np.array([1.0, 0.0, 0.3])
    for k in range(5):
        _feed_left(b, 0.02 + 0.033 * k, here)
    for k, x in enumerate([[0.4, 0.3, 0.2], [1.5, -0.8, 1.0], [0.2, 1.0, 0.5], [0.9, 0.9, 0.1], [0.3, -0.5, 1.2]]):
        _feed_left(b, 0.3 + 0.1 * k, np.array(x))
    sces = b.published("sces", "cease/sces/v1", 0.75)
    last = sces[-1].body
    assert last["ids"].tolist() == [BODY]
    np.testing.assert_allclose(last["x"][0], here, atol=0.05)
    assert b.service.reseeded >= 1


def test_a_stray_detection_is_not_published_three_agreeing_ones_are(cell):
    b = Bench(cell, "tracker", "main")
    x = np.array([0.4, 0.1, 0.3])
    obs = _observation("left", BODY, x, 1e-4)
    b.feed(0.02, "perception", "left", "observations", "cease/observations/v1", obs)  # a false positive, alone
    for k in range(3):  # a part seen in three frames, a second later
        b.feed(1.02 + 0.033 * k, "perception", "left", "observations", "cease/observations/v1", obs)
    sces = b.published("sces", "cease/sces/v1", 1.2)
    published = [m.stamp_ns * 1e-9 for m in sces if len(m.body["ids"])]
    # from the third on (+ the 10 ms the tracker waits for the right rig)
    assert published and min(published) == pytest.approx(1.02 + 0.066 + 0.01, abs=1e-3)


def _feed_left(b: Bench, at: float, x) -> None:
    b.feed(at, "perception", "left", "observations", "cease/observations/v1", _observation("left", BODY, x, 1e-4))


def test_a_lost_track_seen_again_elsewhere_is_tentative_and_one_unmeasured_long_is_dropped(cell):
    b = Bench(cell, "tracker", "main")
    here, there = np.array([1.0, 0.0, 0.3]), np.array([0.3, -1.5, 0.3])
    for k in range(4):
        _feed_left(b, 0.02 + 0.033 * k, here)
    _feed_left(b, 1.5, there)  # unmeasured for 1.4 s (> regate_after): a false detection there must not move it
    for k in range(3):
        _feed_left(b, 2.1 + 0.033 * k, there)  # ... three agreeing ones do
    sces = b.published("sces", "cease/sces/v1", 4.5)
    ids_at = {round(m.stamp_ns * 1e-9, 3): m.body["ids"].tolist() for m in sces}
    assert ids_at[1.4] == [BODY] and ids_at[1.6] == [] and ids_at[2.0] == []  # the stray one: not published
    shown = [m for m in sces if m.stamp_ns * 1e-9 > 2.1 and len(m.body["ids"])]
    assert min(m.stamp_ns * 1e-9 for m in shown) == pytest.approx(2.1 + 0.066 + 0.01, abs=1e-3)
    np.testing.assert_allclose(shown[0].body["x"][0], there, atol=0.01)
    assert ids_at[4.1] == [BODY] and ids_at[4.2] == []  # 2 s (drop_after) after its last measurement: gone
    assert b.service.dropped == 1


def test_the_tracker_keeps_two_hands_apart_through_left_right_swaps(cell):
    """Every third frame the detector exchanges the hands' labels; with the detector's lateral noise (σ 14 cm) the
    exchanged measurements pass the gate, so fused as labelled they would drag both tracks towards each other."""
    b = Bench(cell, "tracker", "main")
    rh, lh = part_label(0, 2), part_label(0, 4)
    right, left = np.array([0.7, -0.2, 0.3]), np.array([0.7, 0.2, 0.3])
    for k in range(30):
        labels = [lh, rh] if k % 3 == 2 and k > 3 else [rh, lh]
        obs = _observation("left", rh, right, 1e-4) | {
            "ids": np.array(labels, np.int32),
            "positions": np.array([right, left]),
            "covariances": np.array([np.eye(3) * 0.14**2] * 2),
            "pixels": np.array([100, 100], np.int32),
        }
        b.feed(0.02 + 0.033 * k, "perception", "left", "observations", "cease/observations/v1", obs)
    b.bus.run_until(1.1)
    tracks = b.service.tracks
    np.testing.assert_allclose(tracks[rh].mean[:3], right, atol=0.005)
    np.testing.assert_allclose(tracks[lh].mean[:3], left, atol=0.005)
    assert b.service.gated == 0

"""The tracker's σ judged against the truth: errors in units of the SCE's own σ, per part, pooled over runs."""

import numpy as np
import pytest

from cease_runtime.bus import Message, Node
from cease_runtime.lockstep import LockstepTransport
from cease_sim.campaign.track_truth import DT, FIELDS, HAND_KEY, TrackCalibration, near_text, pooled, pooled_near, text
from cease_sim.human import PARTS, part_label
from cease_sim.scenario import load_scenario, part_centres


def _sces(ids, x, v, sd_x, sd_v):
    cov = np.zeros((len(ids), 4, 3, 3))
    cov[:, 0] = np.eye(3) * sd_x**2
    cov[:, 1] = cov[:, 3] = np.eye(3) * 0.01
    cov[:, 2] = np.eye(3) * sd_v**2
    return {"ids": np.array(ids), "x": np.asarray(x, float), "v": np.asarray(v, float), "cov": cov}


def test_errors_are_counted_in_the_sces_own_sigma_per_part():
    scenario = load_scenario("handover")
    n = len(scenario.people) * len(PARTS)
    metric = TrackCalibration(Node(LockstepTransport(), "sim", "experiment", "track"), scenario, n)
    t = 3.0
    x = part_centres(scenario, t, n)
    v = (part_centres(scenario, t + DT, n) - part_centres(scenario, t - DT, n)) / (2 * DT)
    hand, body = part_label(0, PARTS.index("RH")), part_label(0, PARTS.index("Body"))
    off = np.array([0.15, 0.0, -0.05])  # 3σ and 1σ of 5 cm along two axes: one beyond 2σ
    first = _sces([hand], [x[hand - 1] + off], [v[hand - 1]], 0.05, 0.2)
    ids, at = [hand, body, n + 1], [x[hand - 1] + off, x[body - 1], x[0]]
    second = _sces(ids, at, [v[hand - 1] + 0.4, v[body - 1], v[0]], 0.05, 0.2)  # the hand's velocity 2σ off
    for sces in (first, second):
        metric.on_sces(Message("k", "cease/sces/v1", 1, round(t * 1e9), "tracker", sces))
    rh, b = metric.sums["RH"], metric.sums["Body"]
    assert rh == pytest.approx([6, 2 * (9 + 1), 2, 3 * 4, 0])  # 2σ is not beyond 2σ
    assert b == pytest.approx([3, 0, 0, 0, 0])  # exact; the id beyond the scenario's parts is left out
    report = pooled([metric.summary(), metric.summary()])
    assert report["RH"] == {
        "axes": 12,
        "x_rms": round(np.sqrt(20 / 6), 3),
        "x_beyond_2": 0.3333,
        "v_rms": 1.414,
        "v_beyond_2": 0.0,
    }
    assert report["all"]["axes"] == 18 and report["LA"]["x_rms"] is None  # a part never tracked has no figure
    assert "RH 1.83 (33 %) / 1.41 (0 %)" in text("cease", report) and "LA – / –" in text("cease", report)


def test_runs_made_before_it_was_measured_pool_to_nothing():
    run = {"track_calibration": {name: [0.0] * len(FIELDS) for name in PARTS}}
    assert pooled([run, {}]) is None and pooled([]) is None
    assert pooled([run])["all"]["axes"] == 0


def test_a_track_claiming_no_uncertainty_is_judged_finite():
    scenario = load_scenario("handover")
    n = len(scenario.people) * len(PARTS)
    metric = TrackCalibration(Node(LockstepTransport(), "sim", "experiment", "track"), scenario, n)
    hand = part_label(0, PARTS.index("RH"))
    sces = _sces([hand], [part_centres(scenario, 3.0, n)[hand - 1] + 0.01], np.zeros((1, 3)), 0.0, 0.0)
    metric.on_sces(Message("k", "cease/sces/v1", 1, 3_000_000_000, "tracker", sces))
    figures = pooled([metric.summary()])["RH"]
    assert np.isfinite(figures["x_rms"]) and figures["x_beyond_2"] == 1.0  # 1 cm off a σ of 0 (taken as 1 µm)


def test_parts_near_the_arm_are_guarded_by_the_nearest_track_of_any_label(arm):
    from cease_model.geometry import capsule_clearance

    scenario = load_scenario("handover")
    n = len(scenario.people) * len(PARTS)
    metric = TrackCalibration(Node(LockstepTransport(), "sim", "experiment", "track"), scenario, n, arm)
    metric.q = np.zeros(6)
    caps = arm.capsules_at(metric.q)
    up = np.array([0.0, 0.0, 1.0])
    above = caps[-1, 3:6] + caps[-1, 6] * up  # on the last link's end, straight up from it

    def at(clearance: float) -> np.ndarray:  # the point above the end that far from the arm's surface
        lo, hi = 0.0, 2.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if capsule_clearance(above + mid * up, caps) < clearance else (lo, mid)
        return above + lo * up

    inside, edge, outside = at(0.1), at(0.29), at(0.31)  # NEAR 0.3 m: the first two count
    truth = np.array([edge, outside, inside, [np.nan] * 3])  # person 0's Body, right arm, right hand, left arm
    side = np.array([1.0, 0.0, 0.0])
    metric.guard(truth, np.array([inside + 0.14 * side, edge + 0.16 * side, outside + side]))  # GUARD 0.15 m
    assert metric.near[0] == pytest.approx([2, 1, 0.14, 0.14**2])
    assert metric.near[1] == pytest.approx([1, 0, 0.14, 0.14**2])  # the hands: the right hand alone, guarded
    other = TrackCalibration(Node(LockstepTransport(), "sim", "experiment", "other"), scenario, n, arm)
    other.q = metric.q
    other.guard(np.array([inside, edge]), np.array([inside + 0.02 * side, edge + 0.04 * side]))
    other.guard(np.array([inside]), np.zeros((0, 3)))  # no track at all: unguarded
    assert other.near[0] == pytest.approx([3, 1, 0.06, 0.02**2 + 0.04**2]) and not other.near[1].any()
    near = pooled_near([metric.summary(), other.summary()])  # pooled over part-instants, not averaged per run
    assert near == {"parts": 5, "unguarded": 0.4, "error_m": 0.0667, "error_rms_m": round(np.sqrt(0.0216 / 3), 4)}
    hands = pooled_near([metric.summary(), other.summary()], HAND_KEY)
    assert hands == {"parts": 1, "unguarded": 0.0, "error_m": 0.14, "error_rms_m": 0.14}
    text = near_text("cease", near, hands)
    assert "5 part-instants, 40.0 % with no track within 0.15 m; the others' nearest track 6.7 cm (rms 8.5) off" in text
    assert text.endswith("; the hands: 1 part-instants, 0.0 % unguarded")
    assert near_text("cease", near, {**hands, "parts": 0}).endswith("; the hands: 0 part-instants, none near")
    assert "hands" not in near_text("cease", near)  # not measured (a run from before)
    two = TrackCalibration(Node(LockstepTransport(), "sim", "experiment", "two"), scenario, 2 * len(PARTS), arm)
    two.q = metric.q
    truth = np.full((2 * len(PARTS), 3), np.nan)  # person 1's parts: ids 6–10, its left hand id 10 (row 9)
    truth[[5, 6, 9]] = inside  # person 1's Body, right arm and left hand, all near
    two.guard(truth, np.array([inside + 0.2 * side]))  # no track within 0.15 m: all three unguarded
    assert two.near[0] == pytest.approx([3, 3, 0, 0]) and two.near[1] == pytest.approx([1, 1, 0, 0])
    assert pooled_near([metric.summary(), {}]) is None


def test_the_guard_is_counted_at_each_sces_message_once_the_arm_has_a_state(arm):
    scenario = load_scenario("handover")
    n = len(scenario.people) * len(PARTS)
    node = Node(LockstepTransport(), "sim", "experiment", "track")
    metric = TrackCalibration(node, scenario, n, arm)
    x = part_centres(scenario, 3.0, n)
    msg = Message("k", "cease/sces/v1", 1, 3_000_000_000, "tracker", _sces([1], x[:1], np.zeros((1, 3)), 0.05, 0.2))
    metric.on_sces(msg)
    assert metric.near.sum() == 0  # no joint state yet
    metric.on_joint_state(Message("k", "cease/joint_state/v1", 1, 0, "arm_driver", {"q": np.zeros(6)}))
    metric.on_sces(msg)
    caps = arm.capsules_at(np.zeros(6))
    from cease_model.geometry import capsule_clearance

    present = x[np.isfinite(x).all(axis=1)]
    assert metric.near[0, 0] == int((capsule_clearance(present, caps) < 0.3).sum())

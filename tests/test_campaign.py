"""The campaign's parts without running the cell: scenes, the TOML writer, the static install, metrics, statistics."""

import tomllib

import numpy as np
import pytest

from cease_model.arm import load_jaka_zu7
from cease_model.cell import default_coos
from cease_model.policies import make_policy, static_states, working_volume_points
from cease_sim.campaign.metrics import NEAR_MISS_M, calibration_pairs, contacts
from cease_sim.campaign.report import build, text_table
from cease_sim.campaign.scenes import EVALUATION_START, FAMILIES, draw_scene, split
from cease_sim.campaign.stats import bootstrap, poisson_rate, reliability, wilson
from cease_sim.campaign.toml_out import dumps
from cease_sim.human import PARTS, part_label
from cease_sim.scenario import build_scenario

ARM = load_jaka_zu7()


def test_toml_writer_round_trips_a_scenario_table():
    table, _ = draw_scene(3, 6.0)
    assert tomllib.loads(dumps(table, "a header\nover two lines")) == table


def test_toml_writer_refuses_what_it_cannot_write():
    with pytest.raises(ValueError, match="non-finite"):
        dumps({"x": float("nan")})
    with pytest.raises(ValueError, match="cannot write a"):
        dumps({"x": object()})


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, EVALUATION_START + 7])
def test_scenes_are_valid_deterministic_and_of_their_family(seed):
    table, drawn = draw_scene(seed, 8.0)
    again, _ = draw_scene(seed, 8.0)
    assert dumps(table) == dumps(again)  # the same scene for every policy and every campaign
    assert drawn["family"] == FAMILIES[seed % len(FAMILIES)]
    scenario = build_scenario(table, "test")  # schema-level semantics: increasing keyframes, known motions
    assert 1 <= len(scenario.people) <= 3
    assert scenario.arm.loop and np.allclose(scenario.arm.waypoints[0], scenario.arm.waypoints[-1])


def test_scene_people_move_within_the_documented_limits():
    t = np.arange(0.0, 8.0, 0.01)
    for seed in (0, 3, 4):
        for person in build_scenario(draw_scene(seed, 8.0)[0], "test").people:
            body = np.array([person.position + (0.0 if person.sway is None else person.sway(x)) for x in t])
            walk = np.linalg.norm(np.diff(body, axis=0), axis=1) / 0.01
            assert walk.max() <= 1.8 + 1e-6  # the peak walking speed
            for part in ("RH", "LH"):
                label = part_label(0, PARTS.index(part))
                hand = np.array([c[lab == label][0, :3] for c, lab in (person.shapes(x, 0) for x in t)]) - body
                assert (np.linalg.norm(np.diff(hand, axis=0), axis=1) / 0.01).max() <= 2.05  # EN ISO 13855


def test_the_link_hold_family_puts_a_hand_on_a_links_path_after_the_arm_started():
    table, drawn = draw_scene(2, 10.0)
    assert drawn["family"] == "link_hold" and drawn["people"][0] == "holder"
    holder = table["people"][0]
    arm = holder.get("right_arm") or holder.get("left_arm")
    first_move = arm["shoulder"]["times"][1]
    assert first_move >= 2.0


def test_nobody_touches_the_arm_when_a_scene_starts():
    """Scene 87 once drew a person standing in the arm's start pose (all four policies then "touched" them from t =
    0 for the whole scene); such a draw is drawn again."""
    from copy import deepcopy

    from cease_sim.campaign.scenes import clear_at_start

    table, _ = draw_scene(87, 12.0)
    assert clear_at_start(table)
    touching = deepcopy(table)
    base = build_scenario(table, "test").arm.waypoints[0]
    tool = ARM.tcp_positions(base)[0]
    touching["people"][0]["position"] = [float(tool[0]), float(tool[1]), -0.75]  # standing where the tool is
    assert not clear_at_start(touching)


def test_seed_ranges_are_training_or_evaluation():
    assert split(range(0, 100)) == "training"
    assert split(range(EVALUATION_START, EVALUATION_START + 5)) == "evaluation"
    with pytest.raises(ValueError, match="mix training"):
        split(range(EVALUATION_START - 2, EVALUATION_START + 2))
    with pytest.raises(ValueError, match="≥ 0"):
        split(range(-1, 3))


def test_static_install_sees_more_of_the_working_volume_than_fixed_and_never_moves():
    coos = default_coos()
    points = working_volume_points()
    static = make_policy("static", coos, score=False)
    fixed = make_policy("fixed", coos, fixed_point=np.array([0.239, 0.045, 0.179]), score=False)

    def seen(states):
        return np.stack([r.in_frustum(states[i], points) for i, r in enumerate(coos.rigs)]).any(0).mean()

    assert static.name == "static"
    np.testing.assert_allclose(static.states, static_states(coos.rigs))
    assert seen(static.states) > seen(fixed.states) + 0.1
    assert (points[:, 2] >= 0).all() and (np.linalg.norm(points, axis=1) <= 0.82 + 1e-9).all()


def test_contact_episodes_split_moving_and_stopped():
    t = np.arange(10) * 0.01
    clearance = np.array([0.1, -0.01, -0.02, 0.1, 0.1, -0.01, -0.01, 0.1, -0.01, 0.1])
    moving = np.array([1, 0, 1, 1, 0, 0, 0, 0, 0, 0], bool)
    c = contacts(t, clearance, moving, 0.01)
    assert (c["contacts_moving"], c["contacts_stopped"]) == (1, 2)
    assert c["contact_s"] == pytest.approx(0.05) and c["contact_moving_s"] == pytest.approx(0.01)
    assert c["contact_stopped_s"] == pytest.approx(0.04) and c["first_contact_s"] == pytest.approx(0.01)
    assert c["near_misses_moving"] == 1 and c["near_moving_s"] == pytest.approx(0.01)  # 0.1 m is not near


def test_near_misses_are_runs_within_5_cm_and_include_contacts():
    t = np.arange(8) * 0.01
    clearance = np.array([0.2, 0.04, 0.03, 0.2, 0.04, -0.01, 0.02, 0.2])
    moving = np.array([0, 1, 1, 0, 1, 0, 0, 0], bool)
    c = contacts(t, clearance, moving, 0.01)
    assert c["near_misses_moving"] == 2 and c["near_moving_s"] == pytest.approx(0.03)
    assert c["contacts_moving"] == 0 and c["contacts_stopped"] == 1  # the touch came with the arm at rest
    assert contacts(t, clearance, np.zeros(8, bool), 0.01)["near_misses_moving"] == 0


def test_calibration_pairs_look_one_horizon_ahead():
    t = np.arange(0.0, 3.0, 0.01)
    clearance = np.where((t > 1.5) & (t < 1.6), NEAR_MISS_M - 0.01, 0.3)
    pairs = calibration_pairs([(0.2, 0.1), (1.0, 0.7), (1.7, 0.4), (2.5, 0.9)], t, clearance)
    assert pairs == [[0.1, 0], [0.7, 1], [0.4, 0]]  # the last horizon passes the end of the run


def test_intervals():
    low, high = wilson(0, 10)
    assert low == 0.0 and 0.25 < high < 0.35
    assert wilson(5, 10)[0] < 0.5 < wilson(5, 10)[1]
    assert poisson_rate(0, 100) == pytest.approx((0.0, 0.036889), abs=1e-5)  # the "rule of three", exact
    values = np.arange(100.0)
    low, high = bootstrap((values,), np.mean)
    assert low < 49.5 < high and bootstrap((values,), np.mean) == (low, high)
    bins = reliability(np.array([[0.05, 0], [0.05, 1], [0.95, 1]]))
    assert [b["n"] for b in bins] == [2, 1] and bins[0]["observed"] == 0.5


def test_report_totals_and_worst_scenes(tmp_path):
    scenes = [{"seed": s, "family": "crowd", "task": "sweep", "people": ["a"], "file": f"f{s}"} for s in (5, 6)]
    base = {"contacts_stopped": 0, "contact_stopped_s": 0.0, "first_contact_s": None, "rest_s": 1.0, "held_s": 0.0}
    base |= {"coverage": {"Body": 0.5, "Avg": 0.5}, "replans": 1, "stops": 0, "cpe": [], "wall_s": 1.0}
    runs = [{"seed": s, "policy": "reference", "segments": 4, "rest_s": 0.5, "held_s": 0.0} for s in (5, 6)]
    runs += [
        {
            **base,
            "seed": 5,
            "policy": "cease",
            "contacts_moving": 2,
            "contact_moving_s": 0.3,
            "min_separation_m": -0.02,
            "segments": 2,
            "calibration": [[0.9, 1]],
        },
        {
            **base,
            "seed": 6,
            "policy": "cease",
            "contacts_moving": 0,
            "contact_moving_s": 0.0,
            "min_separation_m": 0.2,
            "segments": 4,
            "calibration": [[0.1, 0]],
        },
    ]
    report, table = build(scenes, runs, ["cease"], {"duration_s": 4.0}, tmp_path)
    p = report["policies"]["cease"]
    assert report["scenes"] == 2 and p["contacts_moving"] == 2 and p["contact_moving_s"] == 0.3
    assert p["min_separation_m"] == [-0.02, 0.2] and p["productivity"] == 0.75 and p["coverage_avg"] == 0.5
    assert p["scenes_with_moving_contact"] == 1 and p["brier"] == pytest.approx(0.01)
    assert table[0]["stopped_s"] == 0.5
    assert report["worst"][0]["seed"] == 5 and "--seed 5 --policies cease --duration 4" in report["worst"][0]["replay"]
    assert "near_misses_moving" not in p  # runs measured before near misses were: none made up
    assert "near_parts" not in table[0]  # nor the near parts' guard
    runs[2] |= {"near_misses_moving": 3, "near_moving_s": 0.2}
    runs[3] |= {"near_misses_moving": 0, "near_moving_s": 0.0}
    runs[2] |= {"near_arm_tracking": [12.0, 3.0, 0.5, 0.05], "near_arm_tracking_hands": [5.0, 2.0, 0.2, 0.02]}
    runs[3] |= {"near_arm_tracking": [0.0, 0.0, 0.0, 0.0], "near_arm_tracking_hands": [0.0, 0.0, 0.0, 0.0]}
    report, table = build(scenes, runs, ["cease"], {"duration_s": 4.0}, tmp_path)
    p = report["policies"]["cease"]
    assert [(r["near_parts"], r["near_unguarded"]) for r in table] == [(12, 3), (0, 0)]
    assert [(r["near_hand_parts"], r["near_hand_unguarded"]) for r in table] == [(5, 2), (0, 0)]
    assert p["near_arm_tracking_hands"]["unguarded"] == 0.4
    assert "the hands: 5 part-instants, 40.0 % unguarded" in text_table(report)
    for r in runs[2:]:  # runs from before the hands were counted apart (15900's)
        del r["near_arm_tracking_hands"]
    report, table = build(scenes, runs, ["cease"], {"duration_s": 4.0}, tmp_path)
    assert "near_parts" in table[0] and "near_hand_parts" not in table[0]
    assert report["policies"]["cease"]["near_arm_tracking_hands"] is None and "hands" not in text_table(report)
    assert p["near_misses_moving"] == 3 and p["scenes_with_near_misses_moving"] == 1
    assert p["near_moving_s_per_scene"] == pytest.approx(0.1) and p["near_misses_moving_per_scene_ci95"][0] > 0

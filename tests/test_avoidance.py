"""The avoidance experiments end to end: a hand on the arm's path, the planner, contact ground truth."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cease_model.arm import load_jaka_zu7
from cease_sim.avoidance import POSITIONS, avoidance_scenario, people_clearance
from cease_sim.human import PARTS, part_label
from cease_sim.reach import arm_angles_to, reaching_person
from cease_sim.scenario import load_scenario

ARM = load_jaka_zu7()


def _cease(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "cease_cli.main", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize("position", list(POSITIONS))
def test_the_hand_is_held_on_the_arms_path(position):
    base = load_scenario("avoidance")
    scenario, target = avoidance_scenario(base, ARM, position, np.random.default_rng(0), 0.0)
    caps, labels = scenario.shapes(1.0)
    hand = caps[labels == part_label(0, PARTS.index("RH"))][0]
    np.testing.assert_allclose(hand[:3], target, atol=0.005)
    w = base.arm.waypoints
    q = w[0] + POSITIONS[position] * (w[-1] - w[0])
    assert people_clearance(ARM.capsule_segments(q)[0], caps) < 0  # the straight sweep would touch the hand


def test_people_clearance_is_the_least_capsule_gap_and_infinite_with_no_one():
    from cease_model.geometry import segment_segment_distance

    rng = np.random.default_rng(3)
    arm = np.concatenate([rng.uniform(-0.5, 0.5, (9, 6)), rng.uniform(0.03, 0.08, (9, 1))], axis=1)
    people = np.concatenate([rng.uniform(-0.6, 0.6, (14, 6)), rng.uniform(0.04, 0.16, (14, 1))], axis=1)
    people[::3, 3:6] = people[::3, :3]  # heads and hands are spheres
    gaps = segment_segment_distance(arm[:, None, :3], arm[:, None, 3:6], people[None, :, :3], people[None, :, 3:6])
    want = (gaps - arm[:, None, 6] - people[None, :, 6]).min()
    assert people_clearance(arm, people) == pytest.approx(want, abs=1e-12)
    assert people_clearance(arm, people[:0]) == float("inf")


def test_a_target_out_of_reach_is_a_clear_error():
    with pytest.raises(ValueError, match="target"):
        reaching_person("op", np.array([0.3, 0.0, 2.5]), -0.75)
    assert (
        arm_angles_to(reaching_person("op", np.array([0.6, 0.0, 0.3]), -0.75), "right", np.array([3.0, 0, 0])) is None
    )


def test_cease_avoids_the_hand_and_writes_the_table(tmp_path):
    out = _cease(
        "experiment", "avoidance", "--positions", "B", "--trials", "1", "--policies", "cease",
        "--duration", "7", "--out", str(tmp_path),
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    data = json.loads((tmp_path / "avoidance.json").read_text())
    assert data == {"results": {"cease": {"B": 1, "total": 1}}, "trials": 1}
    run = json.loads((tmp_path / "avoidance_trials.json").read_text())["runs"][0]
    assert run["success"] and run["min_clearance_m"] > 0 and run["replans"] >= 1
    assert (tmp_path / "avoidance.png").stat().st_size > 1000
    assert "cease" in out.stdout and "1/1" in out.stdout


def test_the_handover_reports_contacts_separation_and_replans(tmp_path):
    out = _cease("experiment", "scenario", "handover", "--duration", "5", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    report = json.loads((tmp_path / "handover.json").read_text())
    assert {"contacts", "min_separation_m", "replans", "stops"} <= set(report)
    assert report["rejected"] == {}
    assert (tmp_path / "handover.png").stat().st_size > 1000


def test_bad_positions_and_trials_are_clear_errors():
    out = _cease("experiment", "avoidance", "--positions", "A,E")
    assert out.returncode == 2 and "--positions: unknown E" in out.stderr
    out = _cease("experiment", "avoidance", "--trials", "0")
    assert out.returncode == 2 and "--trials" in out.stderr

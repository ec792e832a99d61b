"""A campaign end to end, as small as it gets: one scene, the static install, 2 s; and the command's arguments."""

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from cease_cli import campaign as campaign_cli
from cease_model.detector_model import DetectorModelParams
from cease_sim.campaign import run_campaign
from cease_sim.campaign.runner import Job, rejected_by_service, services_params
from services.arm_driver.watchdog import HOLDS


def test_what_the_services_rejected_is_counted_per_service():
    status = {
        "arm_driver/main": {"rejected_total": 2, "rejected": {"handler": 2}},
        "tracker/main": {"rejected_total": 0, "rejected": {}},
        "arm_planner/main": {"rejected_total": 1, "rejected": {"handler": 1}},
    }
    assert rejected_by_service(status) == {"arm_driver/main": 2, "arm_planner/main": 1}


def test_a_tiny_campaign_writes_its_report(tmp_path):
    report = run_campaign(tmp_path, 10000, 1, ["static"], 2.0, jobs=1, show=False)
    data = json.loads((tmp_path / "campaign.json").read_text())
    assert data["scenes"] == 1 and data["split"] == "evaluation" and data["duration_s"] == 2.0
    assert data["cell"]["ssm"]["directed"] and data["cell"]["coos"]["a_max"] == 2.0  # what the cell ran with
    assert data["cell"]["octree_decay_s"] == 3.0
    assert data["elapsed_s"] > 0.0
    root = Path(__file__).resolve().parents[1]
    if (root / ".git").exists():  # the code it ran: this checkout's commit
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True).stdout
        assert data["code"]["commit"] == head.strip() and isinstance(data["code"]["dirty"], bool)
    services = data["cell"]  # … and what the tracker, the planner, the driver and its watchdog ran with
    assert services["tracker"]["relabel_after"] == 5 and services["tracker"]["max_latency"] == 0.0
    assert services["arm_planner"]["planner"]["sce_padding"] == 0.15 and services["arm_planner"]["cpe_threshold"] == 0.5
    assert services["arm_driver"]["watchdog"]["resume_after"] == 0.5 and services["arm_driver"]["control_hz"] == 100
    model = DetectorModelParams()  # … and each rig's detector, its error model with it
    assert {r: d["labels"]["model"]["pixel_sigma_frac"] for r, d in services["detectors"].items()} == {
        "left": model.pixel_sigma_frac,
        "right": model.pixel_sigma_frac,
    }
    p = data["policies"]["static"]
    assert isinstance(p["rejected_messages"], int) and p["runs_with_rejected"] <= 1  # what the services refused
    assert isinstance(p["contacts_moving"], int) and isinstance(p["contacts_stopped"], int)
    assert isinstance(p["contact_moving_s"], float) and len(p["min_separation_m"]) == 1
    assert 0.0 <= p["coverage_avg"] <= 1.0 and (p["productivity"] is None or p["productivity"] >= 0.0)
    assert p["ssm_violations"] >= 0 and p["ssm_violation_s_per_scene"] >= 0.0 and p["near_misses_moving"] >= 0
    assert set(p["track_calibration"]) == {"Body", "RA", "RH", "LA", "LH", "all"}  # the tracker's σ against the truth
    lost = p["ssm_lost_s_per_scene"]  # the driver's own account of what SSM took, by what limited it
    assert set(lost) == {"part", "limb", "points", "unmonitored", "sigma"} and min(lost.values()) >= 0.0
    assert "SSM took" in (tmp_path / "table.txt").read_text()
    modes = p["mode_s_per_scene"]  # the driver's time by mode, from its arm_status
    assert set(modes) <= {"follow", "braking", "held", "waiting"} and 1.5 < sum(modes.values()) <= 2.0
    held = p["held_by_s_per_scene"]  # the held time by cause, from the driver's own count
    assert set(held) == set(HOLDS) and sum(held.values()) == pytest.approx(modes.get("held", 0.0), abs=0.1)
    assert "protective stops held the arm, by cause" in (tmp_path / "table.txt").read_text()
    assert (tmp_path / "scenes" / "scene-10000.toml").exists()
    assert {r.name for r in (tmp_path / "runs").iterdir()} == {"10000-reference.json", "10000-static.json"}
    with (tmp_path / "runs.csv").open() as f:
        (row,) = list(csv.DictReader(f))
    assert row["policy"] == "static"  # and the run's near parts' guard, for `experiment compare` to pair
    run = json.loads((tmp_path / "runs" / "10000-static.json").read_text())
    for prefix, key in (("near", "near_arm_tracking"), ("near_hand", "near_arm_tracking_hands")):
        assert (int(row[f"{prefix}_parts"]), int(row[f"{prefix}_unguarded"])) == tuple(run[key][:2])
    assert all((tmp_path / name).exists() for name in ("summary.csv", "table.txt", "contacts.png", "calibration.png"))
    assert report["worst"][0]["replay"].startswith("cease experiment campaign --n 1 --seed 10000 --policies static")


def test_a_campaign_with_a_setting_reports_it_and_replays_with_it(tmp_path):
    report = run_campaign(tmp_path, 10000, 1, ["static"], 2.0, jobs=1, show=False, params={"ssm.k_sigma": 0.75})
    assert json.loads((tmp_path / "campaign.json").read_text())["cell"]["params"] == {"ssm.k_sigma": 0.75}
    job = Job(10000, "cease", str(tmp_path / "scenes" / "scene-10000.toml"), 2.0, (("tracker.relabel_after", 3.0),))
    assert services_params(job)["tracker"]["relabel_after"] == 3  # a setting shows in what the services ran with
    runs = {r.name for r in (tmp_path / "runs").iterdir()}
    assert runs == {"10000-reference.json", "10000-static-ssm.k_sigma=0.75.json"}  # the reference runs without it
    assert "--param ssm.k_sigma=0.75 --out" in report["worst"][0]["replay"]
    with pytest.raises(ValueError, match="unknown parameter 'ssm.nothing'"):
        run_campaign(tmp_path / "bad", 10000, 1, ["static"], 2.0, jobs=1, show=False, params={"ssm.nothing": 1.0})
    assert not (tmp_path / "bad").exists()  # refused before any scene was written


def _parse(*argv):
    parser = argparse.ArgumentParser()
    campaign_cli.register(parser.add_subparsers(dest="experiment"))
    return parser.parse_args(["campaign", *argv])


def test_the_command_checks_its_arguments(tmp_path):
    args = _parse("--n", "3", "--policies", "static,cease", "--out", str(tmp_path))
    assert (args.n, args.seed, args.jobs, args.duration) == (3, 10000, 2, 15.0)
    for argv, message in (
        (["--policies", "nbv"], "--policies: unknown nbv"),
        (["--n", "0"], "--n: must be in"),
        (["--jobs", "0"], "--jobs: must be in"),
        (["--duration", "1"], "--duration: must be in"),
        (["--seed", "9999", "--n", "2"], "mix training"),
        (["--param", "ssm.k_sigma=0.5,1"], "one value per parameter"),
        (["--param", "nothing=1"], "unknown parameter 'nothing'"),
    ):
        with pytest.raises(ValueError, match=message):
            args = _parse(*argv, "--out", str(tmp_path))
            args.run(args)


def test_the_campaign_commands_load_from_the_command_line():
    for kind in ("campaign", "coverage-bound", "sweep"):
        cmd = [sys.executable, "-m", "cease_cli.main", "experiment", kind, "--help"]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0 and "usage" in done.stdout, done.stderr

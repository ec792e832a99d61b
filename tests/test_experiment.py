"""Short closed-loop runs of the simulated cell on the lockstep bus (all services, real codec and schemas)."""

import json
import subprocess
import sys

import pytest
import rerun as rr

from cease_sim.cell import Cell
from cease_sim.coverage import run_coverage
from cease_sim.scenario import load_scenario


@pytest.fixture(scope="module")
def exp2():
    return load_scenario("exp2")


def test_same_seed_same_results(exp2):
    a = run_coverage(Cell(exp2, policy="cease", seed=7), 2.0)
    b = run_coverage(Cell(exp2, policy="cease", seed=7), 2.0)
    assert a.coverage == b.coverage
    assert a.cpe == b.cpe and a.cpe_t == b.cpe_t
    assert a.frames == 60


def test_every_service_runs_and_nothing_is_rejected(exp2):
    run = run_coverage(Cell(exp2, policy="cease", seed=1), 2.0)
    from zenoh_helpers import CELL_SERVICES

    assert set(run.status) == set(CELL_SERVICES) - {"metric/main"}  # the metric is the experiment's own node
    for name, status in run.status.items():
        assert status["published"] > 0, name
        assert status["rejected_total"] == 0, (name, status["rejected"])


def test_coverage_ordering_on_a_short_exp2(exp2):
    avg = {p: run_coverage(Cell(exp2, policy=p, seed=0), 10.0).coverage["Avg"] for p in ("fixed", "tcp", "cease")}
    assert avg["cease"] > avg["tcp"]
    assert avg["cease"] > avg["fixed"]


def test_experiment_command_writes_json_plots_and_recording(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "cease_cli.main",
            "experiment",
            "coverage",
            "--scenario",
            "exp1",
            "--policies",
            "cease",
            "--duration",
            "1.5",
            "--seed",
            "3",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    assert "Body" in out.stdout and "cease" in out.stdout
    data = json.loads((tmp_path / "coverage.json").read_text())
    assert data["scenario"] == "exp1" and data["seed"] == 3 and data["duration_s"] == 1.5
    assert set(data["results"]["cease"]) == {"Body", "RA", "RH", "LA", "LH", "Avg"}
    assert data["realtime_factor"]["cease"] > 0
    assert (tmp_path / "coverage.png").stat().st_size > 1000 and (tmp_path / "cpe.png").stat().st_size > 1000
    schema = str(rr.chunk.RrdReader(str(tmp_path / "cease.rrd")).store().schema())
    for entity in (
        "/world/sces",
        "/world/people",
        "/world/arm",
        "/world/rigs/left/camera/depth",
        "/world/rigs/right/safe_region",
        "/cpe",
        "/arm/speed_scale",
    ):
        assert entity in schema, entity
    assert "/arm/ssm_limit" not in schema  # SSM is off in the coverage runs: no limit to report


def test_bad_policy_name_is_a_clear_error():
    out = subprocess.run(
        [sys.executable, "-m", "cease_cli.main", "experiment", "coverage", "--policies", "cease,nbv"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2 and "--policies: unknown nbv" in out.stderr


def test_a_recording_with_ssm_logs_what_limits_the_arm(tmp_path):
    from cease_cell.description import CAMPAIGN_SSM

    cell = Cell(load_scenario("handover"), planner=True, ssm=CAMPAIGN_SSM, out=tmp_path)
    run_coverage(cell, 1.0, record=tmp_path / "ssm.rrd")
    schema = str(rr.chunk.RrdReader(str(tmp_path / "ssm.rrd")).store().schema())
    assert "/arm/ssm_limit" in schema and "/arm/speed_scale" in schema

"""Parity: a distributed run (every service its own process on Zenoh, real time) against the in-process lockstep
run of the same scenario and seed — with the simulated head, and with the real Feetech serial driver talking to
emulated buses over ptys (the sim world owns the emulators and reads the true angles off them).

Tolerance 0.08 on Avg coverage over 12 s. Real time makes the runs differ: under CPU load a perception process
drops frames (sensor streams keep only the newest), the planner's 10 Hz ticks jitter and commands arrive a few
milliseconds late, so the heads look at slightly different moments. 0.08 on the five-part average is one part
unseen for about 5 of the 12 s — far more than such jitter costs (measured: 0.812 and, over the serial driver,
0.804 vs 0.809 in-process), far less than the gap between the policies (≥ 0.09 on exp2).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from zenoh_helpers import CELL_SERVICES

from cease_runtime.loopback import free_port, pids, write_loopback_deploy
from cease_sim.cell import Cell
from cease_sim.coverage import run_coverage
from cease_sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
DURATION = 12.0
TOLERANCE = 0.08
SERVICES = CELL_SERVICES


@pytest.mark.parametrize("head", ["sim", "feetech"])
def test_distributed_coverage_matches_the_in_process_run(tmp_path, head):
    port = free_port()
    deploy = write_loopback_deploy(tmp_path, f"parity{port}", port, SERVICES, duration=DURATION, head=head)
    launch = subprocess.Popen(
        [sys.executable, "-m", "cease_cli.main", "launch", str(deploy), "--duration", str(DURATION)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        cwd=ROOT,
    )
    try:
        assert launch.wait(timeout=240) == 0
    finally:
        if launch.poll() is None:
            os.killpg(launch.pid, signal.SIGKILL)
        for pid in pids(str(deploy)):
            os.kill(pid, signal.SIGKILL)
    distributed = json.loads((tmp_path / "out" / "metric.json").read_text())["coverage"]["Avg"]
    in_process = run_coverage(Cell(load_scenario("exp2"), policy="cease", seed=0), DURATION).coverage["Avg"]
    assert abs(distributed - in_process) <= TOLERANCE, (distributed, in_process)
    assert not list((tmp_path / "out").glob("bus-*"))  # the emulated buses' ports are gone with the sim world

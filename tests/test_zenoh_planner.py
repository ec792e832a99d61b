"""The cell with the arm planner, every service its own process on Zenoh over loopback."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import zenoh
from zenoh_helpers import CELL_SERVICES, alive, status, wait

from cease_runtime.codec import decode
from cease_runtime.loopback import free_port, stop_launcher, write_loopback_deploy
from cease_runtime.schemas import default_registry
from cease_runtime.zenoh_transport import open_session

ROOT = Path(__file__).resolve().parents[1]
SERVICES = [*CELL_SERVICES, "arm_planner/main"]


def test_the_planner_drives_the_arm_across_processes(tmp_path):
    port = free_port()
    name = f"plan{port}"
    deploy = write_loopback_deploy(tmp_path, name, port, SERVICES, duration=60.0, scenario="avoidance")
    log = open(tmp_path / "launch.log", "w")  # noqa: SIM115 - closed below
    launcher = subprocess.Popen(
        [sys.executable, "-m", "cease_cli.main", "launch", str(deploy)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        cwd=ROOT,
    )
    session = open_session(zenoh.Config.from_json5((tmp_path / "client.json5").read_text()))
    seen = {"trajectory": [], "status": [], "q": []}
    registry = default_registry()

    def on_sample(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        env = decode(sample.payload.to_bytes())
        body = registry.check(env.schema, env.body)
        if key.endswith("arm_planner/main/trajectory"):
            seen["trajectory"].append(body["kind"])
        elif key.endswith("arm_driver/main/arm_status"):
            seen["status"].append((body["mode"], body["trajectory_id"]))
        elif key.endswith("arm_driver/main/joint_state"):
            seen["q"].append(body["q"])

    subs = [
        session.declare_subscriber(f"cease/{name}/{k}", on_sample)
        for k in ("arm_planner/main/trajectory", "arm_driver/main/arm_status", "arm_driver/main/joint_state")
    ]
    try:
        wait(lambda: set(SERVICES) <= alive(session, name), 180, "every liveliness token")
        following = lambda: any(m == "follow" and i >= 2 for m, i in seen["status"])  # noqa: E731
        wait(following, 60, "the driver following the planner's sweep (after the dwell)")
        time.sleep(1.0)
        assert "original" in seen["trajectory"]
        q0 = seen["q"][0]
        wait(
            lambda: abs(seen["q"][-1][0] - q0[0]) > 0.5,
            90,  # on a loaded machine late heartbeats stop the arm for a moment, again and again
            f"joint 1 moving along the sweep {seen['status'][-5:]} {seen['trajectory'][-8:]}",
        )
        answers = status(session, name)
        assert answers["arm_planner/main"]["received"] > 0
        assert answers["arm_planner/main"]["rejected_total"] == 0, answers["arm_planner/main"]["rejected"]
        # the driver may refuse a trajectory that raced a brake (counted under "handler"); the planner then replans
        assert set(answers["arm_driver/main"]["rejected"]) <= {"handler"}, answers["arm_driver/main"]["rejected"]
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        stop_launcher(launcher, deploy)
        log.close()

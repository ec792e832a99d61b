"""Every service its own process on Zenoh over loopback: keys, liveliness, status, bad input, restart, cleanup."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from fuzz_payloads import malformed
from zenoh_helpers import CELL_SERVICES, alive, status, wait

from cease_runtime.loopback import free_port, pids, stop_launcher, write_loopback_deploy
from cease_runtime.schemas import default_registry
from cease_runtime.zenoh_transport import open_session

ROOT = Path(__file__).resolve().parents[1]
SERVICES = CELL_SERVICES
# every key a service subscribes to, with the services that do
SUBSCRIBED = {
    "arm_driver/main/joint_state": ["sim_world/main", "perception/left", "perception/right"],
    "arm_driver/main/arm_plan": ["tracker/main", "scheduler/main"],
    "servo_driver/left/head_angles": ["perception/left", "scheduler/main"],
    "servo_driver/left/head_truth": ["sim_world/main"],
    "sim_world/main/frame/left": ["perception/left"],
    "sim_world/main/ground_truth": ["metric/main"],
    "perception/left/observations": ["tracker/main"],
    "perception/left/visibility": ["tracker/main"],
    "tracker/main/sces": ["scheduler/main", "metric/main"],
    "tracker/main/safe_region/left": ["scheduler/main"],
    "scheduler/main/vision_trajectory/left": ["servo_driver/left"],
}


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("zenoh_cell")
    port = free_port()
    name = f"test{port}"
    deploy = write_loopback_deploy(tmp, name, port, SERVICES)
    log = open(tmp / "launch.log", "w")  # noqa: SIM115 - closed in the teardown
    launcher = subprocess.Popen(
        [sys.executable, "-m", "cease_cli.main", "launch", str(deploy)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        cwd=ROOT,
    )
    session = open_session(zenoh.Config.from_json5((tmp / "client.json5").read_text()))
    try:
        wait(lambda: set(SERVICES) <= alive(session, name), 180, "every liveliness token")

        def all_publishing() -> bool:
            answers = status(session, name)
            return all(answers.get(s, {}).get("published", 0) > 0 for s in SERVICES if s != "metric/main")

        wait(all_publishing, 180, "every service publishing")
        yield {"name": name, "session": session, "deploy": deploy, "tmp": tmp, "launcher": launcher}
    finally:
        session.close()
        stop_launcher(launcher, deploy)
        log.close()


def test_every_key_carries_data_and_every_status_answers(cell):
    session, name = cell["session"], cell["name"]
    seen: set[str] = set()
    sub = session.declare_subscriber(f"cease/{name}/**", lambda s: seen.add(str(s.key_expr).split("/", 2)[2]))
    wait(lambda: set(SUBSCRIBED) <= seen, 90, f"data on every key (missing {set(SUBSCRIBED) - seen})")
    sub.undeclare()
    answers = status(session, name)
    assert set(SERVICES) <= set(answers)
    for service in SERVICES:
        assert answers[service]["published"] > 0 or service == "metric/main", service


def test_malformed_payloads_are_rejected_counted_and_survived(cell):
    session, name = cell["session"], cell["name"]
    before = status(session, name)
    registry, rng, sent = default_registry(), np.random.default_rng(3), 0
    schemas = {sub["key"]: sub["schema"] for sub in _subscribed_schemas()}
    # sensor streams keep only the newest sample per key: send in rounds, one payload per key, so that a valid
    # sample arriving meanwhile cannot hide all of a key's malformed ones
    queues = {key: [p for _, p in malformed(schemas[key], registry, rng)] for key in SUBSCRIBED}
    for k in range(max(len(q) for q in queues.values())):
        for key, queue in queues.items():
            if k < len(queue):
                session.put(f"cease/{name}/{key}", queue[k])
                sent += 1
        time.sleep(0.03)
    assert sent >= 500
    expected = {s for subs in SUBSCRIBED.values() for s in subs}

    def all_counted() -> bool:
        now = status(session, name)
        return all(now.get(s, {}).get("rejected_total", 0) > before[s]["rejected_total"] for s in expected)

    wait(all_counted, 60, "rejections counted by every subscriber")
    time.sleep(2.0)
    assert set(SERVICES) <= alive(session, name)
    assert "exited with" not in (cell["tmp"] / "launch.log").read_text()  # nobody died


def _subscribed_schemas() -> list[dict]:
    topic_schema = {
        "joint_state": "cease/joint_state/v1",
        "arm_plan": "cease/arm_plan/v1",
        "head_angles": "cease/head_angles/v1",
        "head_truth": "cease/head_truth/v1",
        "frame": "cease/frame/v1",
        "ground_truth": "cease/ground_truth/v1",
        "observations": "cease/observations/v1",
        "visibility": "cease/visibility/v1",
        "sces": "cease/sces/v1",
        "safe_region": "cease/safe_region/v1",
        "vision_trajectory": "cease/vision_trajectory/v1",
    }
    return [{"key": k, "schema": topic_schema[k.split("/")[2]]} for k in SUBSCRIBED]


def test_a_killed_service_is_restarted_and_the_loop_resumes(cell):
    session, name, deploy = cell["session"], cell["name"], cell["deploy"]
    victims = pids(f"service perception --instance left --config {deploy}")
    assert len(victims) == 1
    os.kill(victims[0], signal.SIGKILL)
    wait(lambda: "perception/left" not in alive(session, name), 10, "the killed service's token to go")
    wait(lambda: "perception/left" in alive(session, name), 120, "the restarted service's token")
    got = []
    sub = session.declare_subscriber(f"cease/{name}/perception/left/observations", lambda s: got.append(1))
    wait(lambda: len(got) >= 5, 60, "observations from the restarted perception")
    sub.undeclare()
    assert "restart 1/3" in (cell["tmp"] / "launch.log").read_text()


def test_launcher_stops_everything_cleanly(cell):
    launcher, deploy = cell["launcher"], cell["deploy"]
    launcher.send_signal(signal.SIGTERM)
    assert launcher.wait(timeout=60) == 0
    assert pids(str(deploy)) == []

"""Every service its own process on Zenoh over loopback: keys, liveliness, status, bad input, restart, cleanup."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from cease_runtime.zenoh_transport import open_session

ROOT = Path(__file__).resolve().parents[1]
SERVICES = [
    "arm_driver/main",
    "servo_driver/left",
    "servo_driver/right",
    "perception/left",
    "perception/right",
    "tracker/main",
    "scheduler/main",
    "metric/main",
    "sim_world/main",
]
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


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _write_deploy(tmp: Path, cell: str, port: int) -> Path:
    (tmp / "router.json5").write_text(
        json.dumps(
            {
                "mode": "router",
                "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    (tmp / "client.json5").write_text(
        json.dumps(
            {
                "mode": "client",
                "connect": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    services = "\n".join(f'  {{ name = "{s.split("/")[0]}", instance = "{s.split("/")[1]}" }},' for s in SERVICES)
    path = tmp / "deploy.toml"
    path.write_text(
        f'cell = "{cell}"\nscenario = "exp2"\npolicy = "cease"\nseed = 0\nout = "out"\n'
        f'[restart]\npolicy = "on-failure"\nmax_restarts = 3\nbackoff_s = 0.2\n'
        f'[[hosts]]\nname = "localhost"\nrouter = "router.json5"\nsession = "client.json5"\n'
        f"services = [\n{services}\n]\n"
    )
    return path


def _alive(session: zenoh.Session, cell: str) -> set[str]:
    return {
        str(r.ok.key_expr).split("@alive/", 1)[1]
        for r in session.liveliness().get(f"cease/{cell}/@alive/**", timeout=1.0)
        if r.ok is not None
    }


def _status(session: zenoh.Session, cell: str) -> dict[str, dict]:
    out = {}
    for r in session.get(f"cease/{cell}/*/*/@status", timeout=2.0):
        if r.ok is not None:
            parts = str(r.ok.key_expr).split("/")
            out[f"{parts[2]}/{parts[3]}"] = json.loads(r.ok.payload.to_string())
    return out


def _wait(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.3)
    raise AssertionError(f"timed out waiting for {what}")


def _pids(pattern: str) -> list[int]:
    out = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("zenoh_cell")
    port = _free_port()
    name = f"test{port}"
    deploy = _write_deploy(tmp, name, port)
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
        _wait(lambda: set(SERVICES) <= _alive(session, name), 180, "every liveliness token")
        yield {"name": name, "session": session, "deploy": deploy, "tmp": tmp, "launcher": launcher}
    finally:
        session.close()
        if launcher.poll() is None:
            launcher.send_signal(signal.SIGTERM)
            try:
                launcher.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(launcher.pid, signal.SIGKILL)
        log.close()
        for pid in _pids(str(deploy)):  # nothing may outlive the launcher
            os.kill(pid, signal.SIGKILL)


def test_every_key_carries_data_and_every_status_answers(cell):
    session, name = cell["session"], cell["name"]
    seen: set[str] = set()
    sub = session.declare_subscriber(f"cease/{name}/**", lambda s: seen.add(str(s.key_expr).split("/", 2)[2]))
    _wait(lambda: set(SUBSCRIBED) <= seen, 30, f"data on every key (missing {set(SUBSCRIBED) - seen})")
    sub.undeclare()
    status = _status(session, name)
    assert set(SERVICES) <= set(status)
    for service in SERVICES:
        assert status[service]["published"] > 0 or service == "metric/main", service


def test_malformed_payloads_are_rejected_counted_and_survived(cell):
    session, name = cell["session"], cell["name"]
    before = _status(session, name)
    for key in SUBSCRIBED:
        for payload in (b"\x00garbage", b"\x81\xa3foo\x01"):  # not msgpack; an envelope without fields
            session.put(f"cease/{name}/{key}", payload)
    expected = {s for subs in SUBSCRIBED.values() for s in subs}

    def all_counted() -> bool:
        now = _status(session, name)
        return all(now.get(s, {}).get("rejected_total", 0) > before[s]["rejected_total"] for s in expected)

    _wait(all_counted, 20, "rejections counted by every subscriber")
    assert set(SERVICES) <= _alive(session, name)


def test_a_killed_service_is_restarted_and_the_loop_resumes(cell):
    session, name, deploy = cell["session"], cell["name"], cell["deploy"]
    pids = _pids(f"service perception --instance left --config {deploy}")
    assert len(pids) == 1
    os.kill(pids[0], signal.SIGKILL)
    _wait(lambda: "perception/left" not in _alive(session, name), 10, "the killed service's token to go")
    _wait(lambda: "perception/left" in _alive(session, name), 120, "the restarted service's token")
    got = []
    sub = session.declare_subscriber(f"cease/{name}/perception/left/observations", lambda s: got.append(1))
    _wait(lambda: len(got) >= 5, 60, "observations from the restarted perception")
    sub.undeclare()
    assert "restart 1/3" in (cell["tmp"] / "launch.log").read_text()


def test_launcher_stops_everything_cleanly(cell):
    launcher, deploy = cell["launcher"], cell["deploy"]
    launcher.send_signal(signal.SIGTERM)
    assert launcher.wait(timeout=60) == 0
    assert _pids(str(deploy)) == []

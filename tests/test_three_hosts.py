"""Three hosts on one machine: a network namespace per host (veth links to a bridge in a fourth), a router each;
the loop closes across them (frames on the arm host → perception on a rig host → tracker → servo command)."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEPLOY = ROOT / "deploy" / "three-hosts.toml"
HOSTS = {"arm": "10.213.0.1", "left": "10.213.0.2", "right": "10.213.0.3"}
PREFIX = f"cz{os.getpid() % 10000}"


def _ip(*args: str, ns: str | None = None) -> None:
    cmd = ["ip", *args] if ns is None else ["ip", "netns", "exec", ns, "ip", *args]
    subprocess.run(cmd, check=True, capture_output=True)


def _cleanup() -> None:
    for name in [*HOSTS, "hub"]:
        subprocess.run(["ip", "netns", "del", f"{PREFIX}-{name}"], capture_output=True)


@pytest.fixture(scope="module")
def network():
    hub = f"{PREFIX}-hub"
    try:
        _ip("netns", "add", hub)
    except (subprocess.CalledProcessError, FileNotFoundError) as exc:
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        _ip("link", "add", "br0", "type", "bridge", ns=hub)
        _ip("link", "set", "br0", "up", ns=hub)
        for name, addr in HOSTS.items():
            ns, veth, peer = f"{PREFIX}-{name}", f"{PREFIX}{name[0]}", f"{PREFIX}{name[0]}h"
            _ip("netns", "add", ns)
            _ip("link", "add", veth, "type", "veth", "peer", "name", peer)
            _ip("link", "set", veth, "netns", ns)
            _ip("link", "set", peer, "netns", hub)
            _ip("link", "set", peer, "master", "br0", ns=hub)
            _ip("link", "set", peer, "up", ns=hub)
            _ip("addr", "add", f"{addr}/24", "dev", veth, ns=ns)
            _ip("link", "set", veth, "up", ns=ns)
            _ip("link", "set", "lo", "up", ns=ns)
        yield
    finally:
        _cleanup()


def _echo_on_arm_host(
    key: str, count: int, timeout: float, session: Path = ROOT / "deploy" / "zenoh" / "client-arm.json5"
) -> subprocess.CompletedProcess:
    argv = ["-m", "cease_cli.main", "echo", key, "--count", str(count), "--session", str(session)]
    return _in("arm", *argv, timeout=timeout)


def _in(host: str, *argv: str, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run Python with ``argv`` in a host's namespace."""
    return subprocess.run(
        ["ip", "netns", "exec", f"{PREFIX}-{host}", sys.executable, *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def _launch(deploy: Path, logs: Path) -> list[tuple]:
    launchers = []
    for name in HOSTS:
        log = open(logs / f"{name}.log", "w")  # noqa: SIM115 - closed in _stop
        argv = [sys.executable, "-m", "cease_cli.main", "launch", str(deploy), "--host", name, "--duration", "150"]
        proc = subprocess.Popen(
            ["ip", "netns", "exec", f"{PREFIX}-{name}", *argv],
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
            cwd=ROOT,
        )
        launchers.append((log, proc))
    return launchers


def _stop(launchers: list[tuple], deploy: Path) -> None:
    for _, proc in launchers:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
    for log, proc in launchers:
        try:
            proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()
    leftover = subprocess.run(["pgrep", "-f", str(deploy)], capture_output=True, text=True).stdout.split()
    for pid in leftover:
        os.kill(int(pid), signal.SIGKILL)
    assert not leftover


def test_the_loop_closes_across_three_hosts(network, tmp_path):
    launchers = _launch(DEPLOY, tmp_path)
    try:
        # on the arm host: servo commands for the left rig, made from frames the left rig's perception processed
        echo = _echo_on_arm_host("cease/cell1/scheduler/main/vision_trajectory/left", 20, 240)
        stamps = [int(s) for s in re.findall(r"'frame_stamp_ns': (-?\d+)", echo.stdout)]
        assert len(stamps) == 20, echo.stdout[-2000:] + echo.stderr[-2000:]
        assert stamps[-1] >= 0  # the SCEs behind the last command came from real frames
        observations = _echo_on_arm_host("cease/cell1/perception/right/observations", 3, 60)
        assert observations.stdout.count("cease/observations/v1") == 3
    finally:
        _stop(launchers, DEPLOY)


WATCH = """
import json, sys, time, zenoh
from cease_runtime.codec import decode
seen = []
with zenoh.open(zenoh.Config.from_file(sys.argv[1])) as s:
    keys = ("cease/cell1/scheduler/main/vision_trajectory/left", "cease/cell1/arm_planner/main/trajectory")
    subs = [s.declare_subscriber(k, lambda x: seen.append(decode(x.payload.to_bytes()).src)) for k in keys]
    time.sleep(float(sys.argv[2]))
    for sub in subs:
        sub.undeclare()
print(json.dumps(seen))
"""

INTRUDE = """
import sys, time, numpy as np, zenoh
from cease_runtime.codec import Envelope, encode
try:
    s = zenoh.open(zenoh.Config.from_file(sys.argv[1]))
except zenoh.ZError:
    print("refused")
    sys.exit(0)
head = {"rig": "left", "t0_ns": 0, "dt": 0.1, "states": np.zeros((11, 2)), "frame_stamp_ns": 0}
arm = {"id": 10**12, "kind": "replan", "segment": 0, "t0_ns": 0, "dt": 0.01, "q": np.zeros((5, 6))}
for k in range(30):
    s.put("cease/cell1/scheduler/main/vision_trajectory/left",
          encode(Envelope("cease/vision_trajectory/v1", k, 0, "intruder/x", head)))
    s.put("cease/cell1/arm_planner/main/trajectory",
          encode(Envelope("cease/arm_trajectory/v1", k, 0, "intruder/x", arm)))
    time.sleep(0.1)
s.close()
print("connected")
"""


def test_without_the_right_certificate_nobody_commands_servos_or_the_arm(network, tmp_path):
    zenoh_dir = ROOT / "deploy" / "zenoh"
    text = DEPLOY.read_text().replace('"zenoh/', f'"{zenoh_dir}/').replace('"../out/three-hosts"', '"out"')
    deploy = tmp_path / "secure.toml"
    deploy.write_text(f'security = "{tmp_path / "certs"}"\n' + text)
    certs = [sys.executable, "-m", "cease_cli.main", "certs", str(deploy)]
    observers = ["--observer", "monitor.arm@arm", "--observer", "intruder.left@left"]
    subprocess.run([*certs, *observers], cwd=ROOT, check=True, capture_output=True)
    # another CA issuing certificates with the cell's names: forgeries
    subprocess.run([*certs, "--out", str(tmp_path / "forged")], cwd=ROOT, check=True, capture_output=True)
    no_cert = json.loads((tmp_path / "certs" / "scheduler.main.json5").read_text())
    for field in ("connect_private_key", "connect_certificate"):
        del no_cert["transport"]["link"]["tls"][field]
    (tmp_path / "no-cert.json5").write_text(json.dumps(no_cert))
    monitor = tmp_path / "certs" / "monitor.arm.json5"
    launchers = _launch(deploy, tmp_path)
    try:
        commands = _echo_on_arm_host("cease/cell1/scheduler/main/vision_trajectory/left", 5, 240, monitor)
        assert commands.stdout.count("cease/vision_trajectory/v1") == 5, commands.stdout[-1000:] + commands.stderr
        watch = subprocess.Popen(
            ["ip", "netns", "exec", f"{PREFIX}-arm", sys.executable, "-c", WATCH, str(monitor), "40"],
            stdout=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        attempts = {
            "a certificate of the cell's CA, not in the cell": tmp_path / "certs" / "intruder.left.json5",
            "no certificate": tmp_path / "no-cert.json5",
            "the scheduler's name from another CA": tmp_path / "forged" / "scheduler.main.json5",
        }
        results = {name: _in("left", "-c", INTRUDE, str(path)).stdout.strip() for name, path in attempts.items()}
        seen, _ = watch.communicate(timeout=90)
    finally:
        _stop(launchers, deploy)
    assert results == {
        "a certificate of the cell's CA, not in the cell": "connected",  # it connects and can do nothing
        "no certificate": "refused",
        "the scheduler's name from another CA": "refused",
    }
    sources = json.loads(seen)
    assert "intruder/x" not in sources  # nothing it put came through
    assert sources.count("scheduler/main") >= 100  # the legitimate commands kept flowing all along

"""Three hosts on one machine: a network namespace per host (veth links to a bridge in a fourth), a router each;
the loop closes across them (frames on the arm host → perception on a rig host → tracker → servo command)."""

from __future__ import annotations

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


def _echo_on_arm_host(key: str, count: int, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(
        [
            "ip",
            "netns",
            "exec",
            f"{PREFIX}-arm",
            sys.executable,
            "-m",
            "cease_cli.main",
            "echo",
            key,
            "--count",
            str(count),
            "--session",
            str(ROOT / "deploy" / "zenoh" / "client-arm.json5"),
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def test_the_loop_closes_across_three_hosts(network, tmp_path):
    launchers = []
    try:
        for name in HOSTS:
            log = open(tmp_path / f"{name}.log", "w")  # noqa: SIM115 - closed below
            launchers.append(
                (
                    log,
                    subprocess.Popen(
                        [
                            "ip",
                            "netns",
                            "exec",
                            f"{PREFIX}-{name}",
                            sys.executable,
                            "-m",
                            "cease_cli.main",
                            "launch",
                            str(DEPLOY),
                            "--host",
                            name,
                            "--duration",
                            "120",
                        ],
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        start_new_session=True,
                        cwd=ROOT,
                    ),
                )
            )
        # on the arm host: servo commands for the left rig, made from frames the left rig's perception processed
        echo = _echo_on_arm_host("cease/cell1/scheduler/main/vision_trajectory/left", 20, 240)
        stamps = [int(s) for s in re.findall(r"'frame_stamp_ns': (-?\d+)", echo.stdout)]
        assert len(stamps) == 20, echo.stdout[-2000:] + echo.stderr[-2000:]
        assert stamps[-1] >= 0  # the SCEs behind the last command came from real frames
        observations = _echo_on_arm_host("cease/cell1/perception/right/observations", 3, 60)
        assert observations.stdout.count("cease/observations/v1") == 3
    finally:
        for _, proc in launchers:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for log, proc in launchers:
            try:
                proc.wait(timeout=40)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
            log.close()
        leftover = subprocess.run(["pgrep", "-f", str(DEPLOY)], capture_output=True, text=True).stdout.split()
        for pid in leftover:
            os.kill(int(pid), signal.SIGKILL)
        assert not leftover

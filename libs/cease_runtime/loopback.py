"""A one-host deployment on loopback written to a folder (router and client configs, deploy file): what tests and
benchmarks that start a real cell use."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
from pathlib import Path

from .files import read_toml
from .resources import scenario_path


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_loopback_deploy(
    folder: Path,
    cell: str,
    port: int,
    services: list[str],
    duration: float = 30.0,
    head: str = "sim",
    scenario: str = "exp2",
    extra: str = "",
    max_restarts: int = 3,
) -> Path:
    """``folder/deploy.toml`` running ``services`` (``"name/instance"``) on one host whose router listens on
    ``127.0.0.1:port``, restarting a failed one ``max_restarts`` times, with the TOML ``extra`` at its end (e.g.
    service parameters); ``folder/client.json5`` is a client of it."""
    for name, mode, side in (("router", "router", "listen"), ("client", "client", "connect")):
        conf = {
            "mode": mode,
            side: {"endpoints": [f"tcp/127.0.0.1:{port}"]},
            "scouting": {"multicast": {"enabled": False}},
        }
        (folder / f"{name}.json5").write_text(json.dumps(conf))
    rigs = ""
    if head == "feetech":  # the servo drivers speak the Feetech protocol to buses the sim world emulates on ptys
        names = [r["name"] for r in read_toml(scenario_path(scenario), "scenario")["rigs"]]
        rigs = "".join(
            f'[[rigs]]\nname = "{n}"\nhead = {{ backend = "feetech", port = "out/bus-{n}", emulate = true }}\n'
            for n in names
        )
    listed = "\n".join(f'  {{ name = "{s.split("/")[0]}", instance = "{s.split("/")[1]}" }},' for s in services)
    path = folder / "deploy.toml"
    path.write_text(
        f'cell = "{cell}"\nscenario = "{scenario}"\npolicy = "cease"\nseed = 0\nout = "out"\n'
        f"duration = {duration}\n{rigs}"
        f'[restart]\npolicy = "on-failure"\nmax_restarts = {max_restarts}\nbackoff_s = 0.2\n'
        f'[[hosts]]\nname = "localhost"\nrouter = "router.json5"\nsession = "client.json5"\n'
        f"services = [\n{listed}\n]\n{extra}"
    )
    return path


def pids(pattern: str) -> list[int]:
    """Processes whose command line contains ``pattern``."""
    out = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def stop_launcher(launcher: subprocess.Popen, deploy: Path, grace: float = 30.0) -> None:
    """SIGTERM a launcher, SIGKILL its group if it does not stop within ``grace``, then any process of ``deploy``."""
    if launcher.poll() is None:
        launcher.send_signal(signal.SIGTERM)
        try:
            launcher.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            os.killpg(launcher.pid, signal.SIGKILL)
    for pid in pids(str(deploy)):  # nothing may outlive the launcher
        os.kill(pid, signal.SIGKILL)

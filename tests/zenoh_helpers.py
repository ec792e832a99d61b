"""Helpers for the tests that run the cell on Zenoh over loopback."""

from __future__ import annotations

import json
import socket
import subprocess
import time
from pathlib import Path

import zenoh

# the processes of a simulated cell (no recorder)
CELL_SERVICES = [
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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_deploy(
    tmp: Path,
    cell: str,
    port: int,
    services_list: list[str],
    duration: float = 30.0,
    head: str = "sim",
    scenario: str = "exp2",
) -> Path:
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
    services = "\n".join(f'  {{ name = "{s.split("/")[0]}", instance = "{s.split("/")[1]}" }},' for s in services_list)
    path = tmp / "deploy.toml"
    path.write_text(
        f'cell = "{cell}"\nscenario = "{scenario}"\npolicy = "cease"\nseed = 0\nout = "out"\n'
        f'duration = {duration}\nhead = "{head}"\n'
        f'[restart]\npolicy = "on-failure"\nmax_restarts = 3\nbackoff_s = 0.2\n'
        f'[[hosts]]\nname = "localhost"\nrouter = "router.json5"\nsession = "client.json5"\n'
        f"services = [\n{services}\n]\n"
    )
    return path


def alive(session: zenoh.Session, cell: str) -> set[str]:
    return {
        str(r.ok.key_expr).split("@alive/", 1)[1]
        for r in session.liveliness().get(f"cease/{cell}/@alive/**", timeout=1.0)
        if r.ok is not None
    }


def status(session: zenoh.Session, cell: str) -> dict[str, dict]:
    out = {}
    for r in session.get(f"cease/{cell}/*/*/@status", timeout=2.0):
        if r.ok is not None:
            parts = str(r.ok.key_expr).split("/")
            out[f"{parts[2]}/{parts[3]}"] = json.loads(r.ok.payload.to_string())
    return out


def wait(predicate, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.3)
    raise AssertionError(f"timed out waiting for {what}")


def pids(pattern: str) -> list[int]:
    out = subprocess.run(["pgrep", "-f", pattern], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]

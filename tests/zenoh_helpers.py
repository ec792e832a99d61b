"""Helpers for the tests that run the cell on Zenoh over loopback."""

from __future__ import annotations

import json
import time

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

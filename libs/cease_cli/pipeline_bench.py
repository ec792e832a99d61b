"""``cease bench pipeline``: the localhost cell (``deploy/bench.toml``), every service its own process — frame →
servo-command latency, message rates, each service's CPU share and the frames perception never got to (dropped)."""

from __future__ import annotations

import argparse
import json
import os
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np

TICK = os.sysconf("SC_CLK_TCK")


def register(kinds: argparse._SubParsersAction) -> None:
    pipe = kinds.add_parser("pipeline", help="frame → servo command latency with every service its own process")
    pipe.add_argument("--duration", type=float, default=20.0, help="seconds measured (after a 3 s warm-up)")
    pipe.add_argument("--json", action="store_true")
    pipe.set_defaults(run=run_pipeline)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (``/proc/<pid>/stat``)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def frames_received(status: dict[str, dict], cell: str) -> dict[str, int]:
    """Per rig: the frames each perception service's handler was handed (``received_by_key``)."""
    out = {}
    for name, st in status.items():
        if name.startswith("perception/"):
            rig = name.split("/", 1)[1]
            out[rig] = int(st.get("received_by_key", {}).get(f"cease/{cell}/sim_world/main/frame/{rig}", 0))
    return out


def run_pipeline(args: argparse.Namespace) -> int:
    from cease_runtime.codec import decode
    from cease_runtime.deploy import load_deploy
    from cease_runtime.launcher import Launcher

    deploy = load_deploy(Path(__file__).resolve().parents[2] / "deploy" / "bench.toml")
    latencies: list[float] = []
    counts: Counter[str] = Counter()
    measuring, stop = threading.Event(), threading.Event()

    def on_sample(sample) -> None:
        if not measuring.is_set():
            return
        key = str(sample.key_expr).split("/", 2)[2]
        counts[key] += 1
        if "/vision_trajectory/" in key:
            env = decode(sample.payload.to_bytes())
            if env.body["frame_stamp_ns"] >= 0:
                latencies.append((env.stamp_ns - env.body["frame_stamp_ns"]) * 1e-6)

    with Launcher(deploy, deploy.host(None), []) as launcher:
        if not launcher.wait_alive(stop):
            raise ValueError("bench pipeline: not every service came up")
        procs = {c.label: c.proc.pid for c in [launcher.router, *launcher.children] if c.proc is not None}
        sub = launcher.session.declare_subscriber(f"cease/{deploy.cell}/**", on_sample)
        end = time.time() + 3.0 + args.duration
        while time.time() < end:
            launcher.announce_start()
            if not measuring.is_set() and time.time() > end - args.duration:
                got0, wall0 = frames_received(launcher.status(), deploy.cell), time.monotonic()
                cpu0 = {k: cpu_seconds(p) for k, p in procs.items()}
                measuring.set()
            time.sleep(0.2)
        measuring.clear()
        wall = time.monotonic() - wall0
        cpu = {k: round(100 * (cpu_seconds(p) - cpu0[k]) / wall, 1) for k, p in procs.items()}
        got1 = frames_received(launcher.status(), deploy.cell)
        sub.undeclare()
    lat = np.array(latencies) if latencies else np.array([np.nan])
    sent = {k.rsplit("/", 1)[1]: v for k, v in counts.items() if "/frame/" in k}
    dropped = {rig: max(sent.get(rig, 0) - (got1.get(rig, 0) - got0.get(rig, 0)), 0) for rig in sent}
    result = {
        "p50_ms": round(float(np.percentile(lat, 50)), 2),
        "p99_ms": round(float(np.percentile(lat, 99)), 2),
        "frames": int(sum(sent.values())),
        "dropped_frames": dropped,
        "commands": len(latencies),
        "cpu_percent": cpu,
        "cpu_total_percent": round(sum(cpu.values()), 1),
        "rates_hz": {k: round(v / args.duration, 1) for k, v in sorted(counts.items())},
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"frame → servo command: p50 {result['p50_ms']:.1f} ms, p99 {result['p99_ms']:.1f} ms over "
        f"{len(latencies)} commands; {result['frames']} frames in {args.duration:g} s, dropped by perception: "
        + ", ".join(f"{rig} {n}" for rig, n in sorted(dropped.items()))
    )
    print(f"CPU (% of one core, {os.cpu_count()} cores): total {result['cpu_total_percent']}")
    for k, v in sorted(cpu.items(), key=lambda kv: -kv[1]):
        print(f"  {k:45s} {v:7.1f} %")
    print("messages:")
    for k, v in result["rates_hz"].items():
        print(f"  {k:45s} {v:7.1f} /s")
    return 0

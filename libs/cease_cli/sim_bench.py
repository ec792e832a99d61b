"""``cease bench sim``: the in-process simulator's speed — the loop's real-time factor, start-up with a cold and a
warm cache, the handler time of every service per simulated second, and optionally one campaign scene per policy."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def register(kinds: argparse._SubParsersAction) -> None:
    """Add ``sim`` to the ``cease bench`` kinds."""
    sim = kinds.add_parser("sim", help="the lockstep simulator: real-time factor, start-up, ms per service")
    sim.add_argument("--scenario", default="exp1")
    sim.add_argument("--policy", default="cease", help="fixed, tcp, cease or static")
    sim.add_argument("--duration", type=float, default=8.0, help="simulated seconds of the timed loop (default 8)")
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--no-startup", action="store_true", help="skip the start-up measurement (two processes)")
    sim.add_argument("--no-cold", action="store_true", help="start-up with the warm caches only")
    sim.add_argument("--campaign", action="store_true", help="also time one campaign scene with each policy")
    sim.add_argument("--campaign-policies", default="static,fixed,tcp,cease")
    sim.add_argument("--campaign-seed", type=int, default=10000)
    sim.add_argument("--campaign-duration", type=float, default=12.0)
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(run=run_sim)


def startup(scenario: str, policy: str) -> dict[str, float]:
    """Seconds to import, build the cell's services and run its first simulated 0.1 s (kernels loaded or
    compiled, grids built or read from the cache), in this process."""
    t0 = time.perf_counter()
    from cease_runtime.bus import Node
    from cease_runtime.lockstep import LockstepTransport
    from cease_sim.cell import Cell
    from cease_sim.scenario import load_scenario

    t1 = time.perf_counter()
    cell = Cell(load_scenario(scenario), policy=policy)
    transport = LockstepTransport()
    for name, instance in cell.services():
        cell.build(name, instance, Node(transport, "sim", name, instance))
    t2 = time.perf_counter()
    transport.run_until(0.1)
    t3 = time.perf_counter()
    return {"import_s": t1 - t0, "build_s": t2 - t1, "first_s": t3 - t2, "total_s": t3 - t0}


def _startup_process(scenario: str, policy: str, env: dict[str, str]) -> dict[str, float]:
    code = f"import json, cease_cli.sim_bench as b; print(json.dumps(b.startup({scenario!r}, {policy!r})))"
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    figures = json.loads(out.stdout.strip().splitlines()[-1])
    return {**figures, "process_s": time.perf_counter() - t0}


def startups(scenario: str, policy: str, cold: bool) -> dict[str, dict[str, float]]:
    """Start-up in fresh processes: with empty caches (numba's and ours, in a temporary folder) then with them
    filled; without ``cold``, once with the user's caches as they are."""
    if not cold:
        return {"warm": _startup_process(scenario, policy, dict(os.environ))}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp, "numba")), CEASE_CACHE_DIR=str(Path(tmp, "cease")))
        return {k: _startup_process(scenario, policy, env) for k in ("cold", "warm")}


def loop(scenario: str, policy: str, duration: float, seed: int) -> dict[str, Any]:
    """The loop (``LockstepTransport.run_until``) over ``duration`` simulated seconds after a warm-up build: its real-
    time factor and each service's handler time in ms per simulated second."""
    from cease_sim.cell import Cell
    from cease_sim.coverage import run_lockstep
    from cease_sim.scenario import load_scenario

    run = run_lockstep(Cell(load_scenario(scenario), policy=policy, seed=seed), duration, {})
    per_service = {k: round(s["handler_ms"] / duration, 2) for k, s in run.status.items()}
    rtf = round(duration / run.wall_s, 2)
    return {"wall_s": round(run.wall_s, 3), "realtime_factor": rtf, "ms_per_sim_s": per_service}


def campaign(seed: int, policies: list[str], duration: float) -> dict[str, float]:
    """Wall seconds of one campaign run (scene ``seed``, the full loop) per policy, in this process."""
    from cease_sim.campaign.runner import Job, run_job
    from cease_sim.campaign.scenes import write_scene

    with tempfile.TemporaryDirectory() as tmp:
        file = write_scene(Path(tmp), seed, duration)["file"]
        out = {}
        for policy in policies:
            t0 = time.perf_counter()
            run_job(Job(seed, policy, file, duration))
            out[policy] = round(time.perf_counter() - t0, 2)
    return out


def run_sim(args: argparse.Namespace) -> int:
    from .experiment_args import policies as _policies

    if not 0 < args.duration <= 3600 or not 2 <= args.campaign_duration <= 600:
        raise ValueError(f"--duration/--campaign-duration: need (0, 3600] and [2, 600] s, got {args.duration}")
    result: dict[str, Any] = {"scenario": args.scenario, "policy": args.policy, "duration_s": args.duration}
    if not args.no_startup:
        result["startup"] = startups(args.scenario, args.policy, not args.no_cold)
    from cease_model.compiled import warm_up

    warm_up()  # the kernels compiled (a first run on a machine) before anything is timed
    result["loop"] = loop(args.scenario, args.policy, args.duration, args.seed)
    if args.campaign:
        names = _policies(args.campaign_policies)
        result["campaign_s_per_run"] = campaign(args.campaign_seed, names, args.campaign_duration)
    if args.json:
        print(json.dumps(result))
        return 0
    lp = result["loop"]
    print(f"{args.scenario}/{args.policy}, {args.duration:g} s simulated in {lp['wall_s']:.2f} s of loop: "
          f"{lp['realtime_factor']:.2f}× real time")  # fmt: skip
    for kind, s in result.get("startup", {}).items():
        print(f"start-up ({kind} cache): {s['process_s']:.2f} s process (imports {s['import_s']:.2f}, build "
              f"{s['build_s']:.2f}, first 0.1 s {s['first_s']:.2f})")  # fmt: skip
    print("handler ms per simulated s: " + ", ".join(f"{k} {v:.1f}" for k, v in lp["ms_per_sim_s"].items()))
    if "campaign_s_per_run" in result:
        runs = result["campaign_s_per_run"]
        print(f"campaign scene {args.campaign_seed}, {args.campaign_duration:g} s: "
              + ", ".join(f"{k} {v:.1f} s" for k, v in runs.items()))  # fmt: skip
    return 0

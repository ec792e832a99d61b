"""``cease bench ...``: benchmarks that print figures (never timed tests)."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from . import arm_bench, failsafe, perception_bench, pipeline_bench, ros2_bench, sim_bench, ssm_bench


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="run a benchmark and print its figures")
    kinds = bench.add_subparsers(dest="bench", required=True)
    coos = kinds.add_parser("coos", help="COOS cycles at default size (2 rigs, 5° grid, 1 s / 10 steps, 5 SCEs)")
    coos.add_argument("--cycles", type=int, default=200, help="timed cycles (default 200)")
    coos.add_argument("--warmup", type=int, default=10, help="untimed cycles first (default 10)")
    coos.add_argument("--seed", type=int, default=0)
    coos.add_argument("--json", action="store_true", help="print one JSON object")
    coos.set_defaults(run=run_coos)
    pipeline_bench.register(kinds)
    register_servo(kinds)
    planner = kinds.add_parser("planner", help="replanning time and octree update time on the avoidance scenes")
    planner.add_argument("--trials", type=int, default=3, help="jittered hands per position A-D (default 3)")
    planner.add_argument("--frames", type=int, default=5, help="frames per rig into each map (default 5)")
    planner.add_argument("--seed", type=int, default=0)
    planner.add_argument("--json", action="store_true", help="print one JSON object")
    planner.set_defaults(run=run_planner)
    failsafe.register(kinds)
    arm_bench.register(kinds)
    ros2_bench.register(kinds)
    perception_bench.register(kinds)
    sim_bench.register(kinds)
    ssm_bench.register(kinds)


def run_coos(args: argparse.Namespace) -> int:
    """COOS cycles on the bench scenes. In a source tree, today's implementation as frozen before issue 16
    (``tests/coos_reference.py``) is timed in the same run, cycle by cycle in alternating order, on the same inputs:
    both figures, the speed-up, and whether every plan was the same."""
    from cease_model.bench_scene import coos_bench_input
    from cease_model.cell import default_coos

    from .references import source_tree_module

    if args.cycles < 1 or args.warmup < 0:
        raise ValueError(f"--cycles/--warmup: need ≥ 1 and ≥ 0, got {args.cycles}, {args.warmup}")
    coos = default_coos()
    inputs = [coos_bench_input(coos, seed=args.seed + i) for i in range(8)]
    planners = {"new": coos}
    module = source_tree_module("coos_reference")
    if module is not None:
        planners["reference"] = module.ReferenceCoos(coos.rigs, coos.grids, coos.params)
    times: dict[str, list[float]] = {k: [] for k in planners}
    plans: dict[str, list] = {k: [] for k in planners}
    for i in range(args.warmup + args.cycles):
        inp = inputs[i % len(inputs)]
        for name in planners if i % 2 == 0 else reversed(planners):
            t0 = time.perf_counter()
            plan = planners[name].plan(inp)
            dt = time.perf_counter() - t0
            if i >= args.warmup:
                times[name].append(dt * 1e3)
                plans[name].append(plan)

    def figures(name: str) -> dict:
        ms = np.array(times[name])
        return {
            "median_ms": round(float(np.median(ms)), 3),
            "p99_ms": round(float(np.percentile(ms, 99)), 3),
            "candidates": int(np.median([p.candidates for p in plans[name]])),
            "cycles": len(ms),
            "potentials": int(np.median([p.potentials for p in plans[name]])),
        }

    result = figures("new")
    if "reference" in planners:
        same = all(
            np.array_equal(a.states, b.states)
            and abs(a.objective - b.objective) <= 1e-9 * max(1.0, abs(b.objective))
            and a.candidates == b.candidates
            for a, b in zip(plans["new"], plans["reference"], strict=True)
        )
        result["reference"] = figures("reference")
        result["speedup"] = round(result["reference"]["median_ms"] / result["median_ms"], 2)
        result["identical_plans"] = same
    if args.json:
        print(json.dumps(result))
        return 0
    print(
        f"COOS cycle: median {result['median_ms']:.2f} ms, p99 {result['p99_ms']:.2f} ms over "
        f"{result['cycles']} cycles; {result['candidates']} candidates evaluated per cycle "
        f"(2 rigs), {result['potentials']} potential SCEs"
    )
    if "reference" in result:
        old = result["reference"]
        print(
            f"before (tests/coos_reference.py, same run, interleaved): median {old['median_ms']:.2f} ms, "
            f"p99 {old['p99_ms']:.2f} ms, {old['candidates']} candidates; speed-up {result['speedup']:.2f}×, "
            f"plans {'identical' if result['identical_plans'] else 'DIFFERENT'} on all {result['cycles']} cycles"
        )
    return 0


def register_servo(kinds: argparse._SubParsersAction) -> None:
    servo = kinds.add_parser(
        "servo", help="head command cycles per second over the emulated bus, with and without faults"
    )
    servo.add_argument("--seconds", type=float, default=3.0)
    servo.add_argument("--faults", type=float, default=0.10, help="share of replies dropped or corrupted (half each)")
    servo.add_argument("--json", action="store_true")
    servo.set_defaults(run=run_servo)


def _servo_cycles(seconds: float, faults: float) -> dict:
    import math

    from cease_feetech.bus import FeetechBus
    from cease_feetech.emulator import BusEmulator, EmulatedServo, FaultPlan
    from cease_feetech.head import FeetechHead, HeadCalibration, ServoCalibration

    cal = HeadCalibration(
        ServoCalibration(1, 2048, 1, math.radians(-150), math.radians(150)),
        ServoCalibration(2, 2048, 1, math.radians(-60), math.radians(80)),
    )
    plan = FaultPlan(drop=faults / 2, corrupt=faults / 2, seed=1)
    emulator = BusEmulator([EmulatedServo(1), EmulatedServo(2)], plan)
    with emulator as emu, FeetechBus(emu.port) as bus, FeetechHead(bus, cal) as head:
        cycles, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            head.command(np.radians([40.0 * math.sin(cycles / 50), 10.0]))
            head.step(0.0)
            cycles += 1
        dt = time.perf_counter() - t0
        return {
            "faults": faults,
            "cycles_per_s": round(cycles / dt, 1),
            "failed_reads": head.faults["read"],
            "retries": bus.faults["retry"],
            "injected": emu.injected,
            "cycles": cycles,
        }


def run_servo(args: argparse.Namespace) -> int:
    rows = [_servo_cycles(args.seconds, 0.0), _servo_cycles(args.seconds, args.faults)]
    if args.json:
        print(json.dumps(rows))
    else:
        for r in rows:
            print(
                f"faults {r['faults']:.0%}: {r['cycles_per_s']:.0f} head cycles/s (sync write + sync read of both "
                f"servos), {r['failed_reads']} failed reads of {r['cycles']}, {r['injected']} faults injected"
            )
    return 0


def run_planner(args: argparse.Namespace) -> int:
    from cease_sim.planner_bench import planner_bench

    if not (1 <= args.trials <= 50 and 1 <= args.frames <= 100):
        raise ValueError(f"--trials/--frames: need 1..50 and 1..100, got {args.trials}, {args.frames}")
    r = planner_bench(args.trials, args.frames, args.seed)
    if args.json:
        print(json.dumps(r))
    else:
        rp, oc, ex = r["replan_ms"], r["octree_update_ms"], r["map_export_ms"]
        print(
            f"replanning: p50 {rp['p50']:.1f} ms, p95 {rp['p95']:.1f} ms over {rp['n']} replans "
            f"({r['replan_failures']} without a path); octree update per frame: p50 {oc['p50']:.2f} ms, "
            f"p95 {oc['p95']:.2f} ms ({r['cloud_points']} points, {oc['n']} frames; perception's cloud before it "
            f"p50 {r['cloud_ms']['p50']:.2f} ms); map to the scenes (FCL's octree built when a check first needs "
            f"it): p50 {ex['p50']:.1f} ms; the hand blocks the straight path in {r['straight_path_blocked']} scenes"
        )
    return 0

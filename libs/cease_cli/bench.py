"""``cease bench ...``: benchmarks that print figures (never timed tests)."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cease_model.bench_scene import coos_bench_input
from cease_model.cell import default_coos


def register(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="run a benchmark and print its figures")
    kinds = bench.add_subparsers(dest="bench", required=True)
    coos = kinds.add_parser("coos", help="COOS cycles at default size (2 rigs, 5° grid, 1 s / 10 steps, 5 SCEs)")
    coos.add_argument("--cycles", type=int, default=200, help="timed cycles (default 200)")
    coos.add_argument("--warmup", type=int, default=10, help="untimed cycles first (default 10)")
    coos.add_argument("--seed", type=int, default=0)
    coos.add_argument("--json", action="store_true", help="print one JSON object")
    coos.set_defaults(run=run_coos)


def run_coos(args: argparse.Namespace) -> int:
    if args.cycles < 1 or args.warmup < 0:
        raise ValueError(f"--cycles/--warmup: need ≥ 1 and ≥ 0, got {args.cycles}, {args.warmup}")
    coos = default_coos()
    inputs = [coos_bench_input(coos, seed=args.seed + i) for i in range(8)]
    times, candidates, potentials = [], [], []
    for i in range(args.warmup + args.cycles):
        inp = inputs[i % len(inputs)]
        t0 = time.perf_counter()
        plan = coos.plan(inp)
        dt = time.perf_counter() - t0
        if i >= args.warmup:
            times.append(dt * 1e3)
            candidates.append(plan.candidates)
            potentials.append(plan.potentials)
    ms = np.array(times)
    result = {
        "median_ms": round(float(np.median(ms)), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
        "candidates": int(np.median(candidates)),
        "cycles": len(ms),
        "potentials": int(np.median(potentials)),
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"COOS cycle: median {result['median_ms']:.2f} ms, p99 {result['p99_ms']:.2f} ms over "
            f"{result['cycles']} cycles; {result['candidates']} candidates evaluated per cycle "
            f"(2 rigs), {result['potentials']} potential SCEs"
        )
    return 0

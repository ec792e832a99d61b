"""``cease experiment coverage``: the paper's temporal-coverage experiment (Table I) on the in-process bus."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from . import arm_experiments, campaign
from .experiment_args import param_grid
from .experiment_args import policies as _policies


def register(sub: argparse._SubParsersAction) -> None:
    exp = sub.add_parser("experiment", help="run one of the paper's experiments in simulation")
    kinds = exp.add_subparsers(dest="experiment", required=True)
    cov = kinds.add_parser("coverage", help="temporal coverage of the five body parts (paper Table I)")
    cov.add_argument("--scenario", default="exp1", help="exp1, exp2 or a path to a scenario TOML file")
    cov.add_argument("--policies", default="fixed,tcp,cease", help="comma-separated: fixed, tcp, cease")
    cov.add_argument("--seed", type=int, default=0)
    cov.add_argument("--out", type=Path, default=Path("out"))
    cov.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    cov.add_argument("--no-record", action="store_true", help="skip the rerun recordings")
    cov.add_argument(
        "--perfect-detector", action="store_true", help="labels without the detector error model (the paper's sim)"
    )
    cov.set_defaults(run=run_coverage_command)
    sweep = kinds.add_parser("sweep", help="CEASE coverage over a grid of parameters (the documented tuning)")
    sweep.add_argument("--scenarios", default="exp1,exp2")
    sweep.add_argument("--seed", type=int, default=0)
    sweep.add_argument("--duration", type=float, default=15.0)
    sweep.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=V1,V2",
        help="a Cell field (scheduler_hz, min_pixels), a CoosParams field (gamma, alpha, smooth_sigma, a_max, ...), "
        "ssm.<field>, tracker.<field>, potentials.<field>, planner.<field> or watchdog.<field>",
    )
    sweep.add_argument("--out", type=Path, default=Path("out"))
    sweep.add_argument(
        "--campaign-seed",
        type=int,
        default=None,
        help="sweep on the campaign scenes from this seed (training seeds < 10000 only) instead of --scenarios",
    )
    sweep.add_argument("--n", type=int, default=10, help="campaign scenes (with --campaign-seed)")
    sweep.add_argument("--jobs", type=int, default=1, help="parallel processes (with --campaign-seed)")
    sweep.set_defaults(run=run_sweep_command)
    arm_experiments.register(kinds)
    campaign.register(kinds)


def _progress(policy: str, duration: float):
    def show(t: float) -> None:
        done = int(30 * t / duration)
        sys.stderr.write(f"\r  {policy:6s} [{'#' * done}{'.' * (30 - done)}] {t:5.1f}/{duration:.0f} s")
        sys.stderr.flush()

    return show


def table(scenario: str, results: dict[str, dict[str, float]]) -> str:
    """The results in the layout of the paper's Table I."""
    from cease_sim.human import PARTS

    cols = [*PARTS, "Avg"]
    lines = [f"{'Scenario':10s} {'Method':8s} " + " ".join(f"{c:>6s}" for c in cols)]
    for k, (policy, cov) in enumerate(results.items()):
        lines.append(f"{scenario if k == 0 else '':10s} {policy:8s} " + " ".join(f"{cov[c]:6.3f}" for c in cols))
    return "\n".join(lines)


def run_coverage_command(args: argparse.Namespace) -> int:
    from cease_sim.cell import Cell
    from cease_sim.coverage import run_coverage
    from cease_sim.plots import coverage_bars, cpe_over_time
    from cease_sim.scenario import load_scenario

    policies = _policies(args.policies)
    scenario = load_scenario(args.scenario)
    duration = scenario.duration if args.duration is None else args.duration
    if not 0 < duration <= 36000:
        raise ValueError(f"--duration: must be in (0, 36000] s, got {duration}")
    args.out.mkdir(parents=True, exist_ok=True)
    results, rtf, series, detected = {}, {}, {}, {}
    print(f"scenario {scenario.name} ({scenario.source}), seed {args.seed}, {duration:g} s simulated")
    for policy in policies:
        cell = Cell(scenario, policy=policy, seed=args.seed, error_model=not args.perfect_detector)
        record = None if args.no_record else args.out / f"{policy}.rrd"
        run = run_coverage(cell, duration, record, _progress(policy, duration))
        sys.stderr.write(f"\r  {policy:6s} done: Avg {run.coverage['Avg']:.3f}, {run.realtime_factor:.1f}× real time\n")
        results[policy], rtf[policy] = run.coverage, round(run.realtime_factor, 2)
        detected[policy] = run.detected
        series[policy] = (run.cpe_t, run.cpe)
        if policy == "fixed":
            deg = [np.rad2deg(rig.aim(cell.fixed_point)) for rig in cell.coos.rigs]  # every rig, not just two
            print(
                f"  fixed: aims at the working-volume centre {cell.fixed_point.round(3).tolist()} m, vision states "
                + ", ".join(f"{n} ({d[0]:.1f}°, {d[1]:.1f}°)" for n, d in zip(cell.rig_names, deg, strict=True))
            )
    detector = "perfect detector" if args.perfect_detector else "labels + detector error model"
    print(f"visible coverage (some camera sees ≥ 20 px of the part; {detector}):")
    print(table(scenario.name, results))
    print("detected coverage (some rig's detector reported the part):")
    print(table(scenario.name, detected))
    print("real-time factor: " + ", ".join(f"{p} {v:.1f}×" for p, v in rtf.items()))
    out = {
        "scenario": scenario.name,
        "seed": args.seed,
        "duration_s": duration,
        "realtime_factor": rtf,
        "results": results,
        "detected": detected,
        "detector": detector,
    }
    (args.out / "coverage.json").write_text(json.dumps(out, indent=2) + "\n")
    coverage_bars(results, f"Temporal coverage, {scenario.name}", args.out / "coverage.png")
    cpe_over_time(series, f"CPE over time, {scenario.name}", args.out / "cpe.png")
    written = ["coverage.json", "coverage.png", "cpe.png"] + ([] if args.no_record else [f"{p}.rrd" for p in policies])
    print("wrote " + ", ".join(str(args.out / w) for w in written))
    return 0


def run_campaign_sweep(args: argparse.Namespace) -> int:
    """``--campaign-seed``: the grid on a training campaign, ranked (:mod:`cease_sim.campaign.sweep`)."""
    from cease_sim.campaign.sweep import sweep_campaign, sweep_line, training_scenes

    seeds = training_scenes(args.campaign_seed, args.n)
    grid = param_grid(args.param, campaign=True)
    print(f"sweep: {len(grid)} settings × scenes {seeds.start}…{seeds[-1]} (training), cease, {args.duration:g} s")
    rows = sweep_campaign(args.out, seeds, grid, args.duration, args.jobs)
    print("best first (fewest moving contacts, productivity ≥ 0.8, worst family's coverage, mean coverage):")
    for row in rows:
        print("  " + sweep_line(row))
    summary = {"campaign_seed": args.campaign_seed, "n": args.n, "duration_s": args.duration, "rows": rows}
    (args.out / "sweep.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"wrote {args.out / 'sweep.json'}")
    return 0


def run_sweep_command(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from cease_cell.description import DEFAULT_COOS
    from cease_model.coos import CoosParams
    from cease_sim.cell import Cell
    from cease_sim.coverage import run_coverage
    from cease_sim.scenario import load_scenario

    if args.campaign_seed is not None:
        return run_campaign_sweep(args)
    scenarios = [load_scenario(s) for s in args.scenarios.split(",")]
    rows = []
    for setting in param_grid(args.param):
        coos = replace(DEFAULT_COOS, **{k: v for k, v in setting.items() if k in CoosParams.__dataclass_fields__})
        cell_kw = {k: type(getattr(Cell, k, v))(v) for k, v in setting.items() if k in Cell.__dataclass_fields__}
        avgs = {}
        for sc in scenarios:
            cell = Cell(sc, policy="cease", seed=args.seed, coos_params=coos, **cell_kw)
            avgs[sc.name] = run_coverage(cell, args.duration).coverage["Avg"]
        rows.append({"params": setting, "avg": avgs})
        print(f"{setting}: " + ", ".join(f"{k} {v:.3f}" for k, v in avgs.items()), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sweep.json").write_text(
        json.dumps({"seed": args.seed, "duration_s": args.duration, "rows": rows}, indent=2)
    )
    return 0

"""``cease experiment avoidance`` and ``cease experiment scenario``: the arm planner's experiments (paper §V-C)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cease_model.policies import POLICY_NAMES

from .experiment_args import policies


def register(kinds: argparse._SubParsersAction) -> None:
    av = kinds.add_parser("avoidance", help="a hand held still on the arm's path; success = goal reached, no contact")
    av.add_argument("--positions", default="A,B,C,D", help="comma-separated: A, B, C, D (20/40/60/80 %% of the sweep)")
    av.add_argument("--trials", type=int, default=3, help="trials per position, each with a jittered hand")
    av.add_argument("--policies", default="fixed,tcp,cease")
    av.add_argument("--seed", type=int, default=0)
    av.add_argument("--jitter", type=float, default=0.03, help="m, uniform in x, y, z")
    av.add_argument("--duration", type=float, default=10.0, help="simulated seconds per trial")
    av.add_argument("--scenario", default="avoidance")
    av.add_argument("--out", type=Path, default=Path("out"))
    av.add_argument("--perfect-detector", action="store_true", help="labels without the detector error model")
    av.set_defaults(run=run_avoidance_command)
    sc = kinds.add_parser("scenario", help="run a scenario with the arm planner: contacts, separation, replans")
    sc.add_argument("name", help="a scenario name (deploy/scenarios) or path, e.g. handover")
    sc.add_argument("--policy", default="cease", choices=POLICY_NAMES)
    sc.add_argument("--seed", type=int, default=0)
    sc.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    sc.add_argument("--ssm", action="store_true", help="directed speed and separation monitoring (the campaign's)")
    sc.add_argument("--out", type=Path, default=Path("out"))
    sc.add_argument("--perfect-detector", action="store_true", help="labels without the detector error model")
    sc.set_defaults(run=run_scenario_command)


def _run_arm(scenario, policy: str, seed: int, duration: float, ssm: bool = False, perfect: bool = False):
    """One planner run on the lockstep bus; returns the contact metric and the planner's status."""
    from cease_cell.description import CAMPAIGN_SSM
    from cease_sim.avoidance import ContactMetric
    from cease_sim.cell import Cell
    from cease_sim.coverage import run_lockstep

    ssm_params = CAMPAIGN_SSM if ssm else None
    cell = Cell(scenario, policy=policy, seed=seed, planner=True, ssm=ssm_params, error_model=not perfect)
    run = run_lockstep(cell, duration, {"contact": lambda node: ContactMetric(node, scenario, cell.arm)})
    return run.observers["contact"], run.status


def run_avoidance_command(args: argparse.Namespace) -> int:
    from cease_model.arm import load_jaka_zu7
    from cease_sim.avoidance import POSITIONS, avoidance_scenario
    from cease_sim.plots import tool_paths
    from cease_sim.scenario import load_scenario

    chosen = policies(args.policies)
    positions = [p.strip() for p in args.positions.split(",") if p.strip()]
    bad = [p for p in positions if p not in POSITIONS]
    if bad or not positions:
        raise ValueError(f"--positions: unknown {', '.join(bad) or '(none)'}; expected some of {', '.join(POSITIONS)}")
    if not 1 <= args.trials <= 100:
        raise ValueError(f"--trials: must be in [1, 100], got {args.trials}")
    if not 0 <= args.jitter <= 0.1:
        raise ValueError(f"--jitter: must be in [0, 0.1] m, got {args.jitter}")
    base, arm = load_scenario(args.scenario), load_jaka_zu7()
    args.out.mkdir(parents=True, exist_ok=True)
    results = {p: {**dict.fromkeys(positions, 0), "total": 0} for p in chosen}
    trials, paths = [], {p: [] for p in chosen}
    for policy in chosen:
        for position in positions:
            for trial in range(args.trials):
                rng = np.random.default_rng([args.seed, ord(position), trial])
                scenario, hand = avoidance_scenario(base, arm, position, rng, args.jitter)
                metric, _ = _run_arm(scenario, policy, args.seed, args.duration, perfect=args.perfect_detector)
                summary = metric.summary()
                results[policy][position] += summary["success"]
                results[policy]["total"] += summary["success"]
                trials.append({"policy": policy, "position": position, "trial": trial, "hand": hand.round(4).tolist()})
                trials[-1].update(summary)
                paths[policy].append((metric.original_tcp, np.array(metric.tcp), hand))
                verdict = "ok" if summary["success"] else "FAIL"
                sys.stderr.write(
                    f"  {policy:6s} {position} #{trial}: {verdict} (clearance {summary['min_clearance_m']:.3f} m, "
                    f"replans {summary['replans']}, stops {summary['stops']}, hand seen early "
                    f"{summary['hand_seen_early']})\n"
                )
    print(f"{'method':8s} " + " ".join(f"{p:>3s}" for p in positions) + "  total")
    for policy, row in results.items():
        n = args.trials * len(positions)
        print(f"{policy:8s} " + " ".join(f"{row[p]:3d}" for p in positions) + f"  {row['total']}/{n}")
    (args.out / "avoidance.json").write_text(json.dumps({"results": results, "trials": args.trials}, indent=2) + "\n")
    (args.out / "avoidance_trials.json").write_text(json.dumps({"seed": args.seed, "runs": trials}, indent=2) + "\n")
    tool_paths(paths, args.out / "avoidance.png")
    print(f"wrote {args.out / 'avoidance.json'}, {args.out / 'avoidance_trials.json'}, {args.out / 'avoidance.png'}")
    return 0


def run_scenario_command(args: argparse.Namespace) -> int:
    from cease_sim.plots import cpe_and_paths
    from cease_sim.scenario import load_scenario

    scenario = load_scenario(args.name)
    duration = scenario.duration if args.duration is None else args.duration
    if not 0 < duration <= 3600:
        raise ValueError(f"--duration: must be in (0, 3600] s, got {duration}")
    args.out.mkdir(parents=True, exist_ok=True)
    metric, status = _run_arm(scenario, args.policy, args.seed, duration, args.ssm, args.perfect_detector)
    summary = metric.summary()
    planner = status.get("arm_planner/main", {})
    report = {
        "scenario": scenario.name,
        "policy": args.policy,
        "ssm": args.ssm,
        "detector": "perfect" if args.perfect_detector else "labels + error model",
        "seed": args.seed,
        "duration_s": duration,
        "contacts": int(sum(c < 0 for _, c in metric.clearance)),
        "contact_s": summary["contact_s"],
        "contact_moving_s": summary["contact_moving_s"],
        "min_separation_m": summary["min_clearance_m"],
        "replans": summary["replans"],
        "stops": summary["stops"],
        "rejected": planner.get("rejected", {}),
    }
    print(
        f"{scenario.name} ({args.policy}, {duration:g} s): contacts {report['contacts']} "
        f"({report['contact_s']:.2f} s, {report['contact_moving_s']:.2f} s of them with the arm moving), "
        f"minimum separation {report['min_separation_m']:.3f} m, "
        f"replans {report['replans']}, stops {report['stops']}"
    )
    name = scenario.name + ("-ssm" if args.ssm else "")
    (args.out / f"{name}.json").write_text(json.dumps(report, indent=2) + "\n")
    replans = [t for t, k in metric.events if k in ("replan", "stop")]
    title = f"{scenario.name}, {args.policy}: CPE and end-effector paths"
    figure = args.out / f"{name}.png"
    cpe_and_paths(metric.cpe, replans, metric.original_tcp, np.array(metric.tcp), title, figure)
    print(f"wrote {args.out / (name + '.json')}, {figure}")
    return 0

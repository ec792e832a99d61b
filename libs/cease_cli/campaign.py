"""``cease experiment campaign``: randomized dynamic scenes, every policy on the same scenes, the full loop."""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

from .experiment_args import jobs as _jobs
from .experiment_args import param_grid
from .experiment_args import policies as _policies


def register(kinds: argparse._SubParsersAction) -> None:
    """Add ``campaign`` to the ``cease experiment`` kinds."""
    c = kinds.add_parser(
        "campaign",
        help="N randomized scenes × policies with the planner: contacts, separation, productivity, coverage, CPE",
        description="Scene seeds below 10000 are for training (choosing parameters), from 10000 on for evaluation.",
    )
    c.add_argument("--n", type=int, default=10, help="number of scenes")
    c.add_argument("--seed", type=int, default=10000, help="the first scene's seed (training < 10000 ≤ evaluation)")
    c.add_argument(
        "--policies",
        default="static,fixed,tcp,cease",
        help="comma-separated: static, fixed, tcp, cease; oracle (CEASE's cell knowing the people: a bound)",
    )
    c.add_argument("--out", type=Path, default=Path("out/campaign"))
    c.add_argument("--jobs", type=int, default=2, help="parallel processes")
    c.add_argument("--duration", type=float, default=15.0, help="simulated seconds per scene")
    c.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a setting of the policies' cell (as `experiment sweep --param`, one value; repeatable), e.g. "
        "ssm.k_sigma=0.75; reported in campaign.json's cell; the no-people references run without it",
    )
    c.set_defaults(run=run_campaign_command)
    p = kinds.add_parser(
        "compare",
        help="one policy against each other, paired on the same scenes, over one or more campaign directories",
    )
    p.add_argument("dirs", type=Path, nargs="+", help="campaign output directories (campaign.json, runs.csv)")
    p.add_argument("--policy", default="cease", help="the policy compared with every other one")
    p.add_argument("--out", type=Path, default=None, help="also write the comparison as JSON here")
    p.add_argument(
        "--ignore-cell",
        default="",
        help="comma-separated cell fields (e.g. ssm.own_sigma) whose difference between the campaigns changes nothing",
    )
    p.set_defaults(run=run_compare_command)
    b = kinds.add_parser(
        "coverage-bound",
        help="per scene family, the coverage the campaign's rigs could reach with hindsight aims, beside each policy's",
        description="Every sampled frame, each rig's parts seen from a pan/tilt grid; the best fixed aims, the best "
        "servo-speed-limited aim trajectories and the best aims frame by frame (cease_sim.campaign.coverage_bound).",
    )
    b.add_argument("dir", type=Path, help="a finished campaign directory (campaign.json, scenes/)")
    b.add_argument("--every", type=float, default=0.2, help="s between sampled frames")
    b.add_argument("--pan-step", type=float, default=15.0, help="grid step in pan, degrees")
    b.add_argument("--tilt-step", type=float, default=15.0, help="grid step in tilt, degrees")
    b.add_argument("--jobs", type=int, default=2, help="parallel processes")
    b.set_defaults(run=run_bound_command)
    d = kinds.add_parser(
        "diagnose",
        help="replay every run of a campaign with a moving contact or an SSM violation and say why each happened",
        description="Each incident classified by the part's cameras, detector and track in the 1.5 s before "
        "(out_of_view, occluded, detector, tracker, reaction: cease_sim.campaign.diagnose); DIR/diagnosis.json.",
    )
    d.add_argument("dir", type=Path, help="a finished campaign directory (campaign.json, runs.csv, scenes/)")
    d.add_argument("--policies", default=None, help="comma-separated policies to replay (default: all)")
    d.add_argument("--jobs", type=int, default=2, help="parallel processes")
    d.set_defaults(run=run_diagnose_command)


def run_campaign_command(args: argparse.Namespace) -> int:
    from cease_sim.campaign import run_campaign
    from cease_sim.campaign.report import text_table

    names = _policies(args.policies, extra=("oracle",))
    if not 1 <= args.n <= 10000:
        raise ValueError(f"--n: must be in [1, 10000], got {args.n}")
    _jobs(args.jobs)
    if not 2.0 <= args.duration <= 600.0:
        raise ValueError(f"--duration: must be in [2, 600] s, got {args.duration}")
    settings = param_grid(args.param, campaign=True)
    if len(settings) != 1:
        raise ValueError(f"--param: one value per parameter in a campaign (a grid is a sweep), got {args.param}")
    given = "".join(f", {k}={v:g}" for k, v in settings[0].items())
    scenes = f"scenes {args.seed}…{args.seed + args.n - 1}"
    print(f"campaign: {scenes}, policies {', '.join(names)}, {args.duration:g} s{given}")
    start = time.perf_counter()
    report = run_campaign(args.out, args.seed, args.n, names, args.duration, args.jobs, params=settings[0])
    print(text_table(report))
    print("worst (scene, policy): replay with")
    for w in report["worst"][:5]:
        print(
            f"  {w['seed']} {w['policy']:6s} moving contact {w['contact_moving_s']:.2f} s, "
            f"separation {w['min_separation_m']:.3f} m: {w['replay']}"
        )
    print(f"{(time.perf_counter() - start) / 60:.1f} min; {report['cpu_s_per_scene']:.0f} s of runs per scene")
    print(
        f"wrote {args.out / 'campaign.json'}, runs.csv, summary.csv, table.txt, "
        + ", ".join(Path(f).name for f in report["figures"])
    )
    return 0


def run_compare_command(args: argparse.Namespace) -> int:
    from cease_sim.campaign import paired

    campaigns = []
    for d in args.dirs:
        try:
            info = json.loads((d / "campaign.json").read_text())
            with (d / "runs.csv").open(newline="") as f:
                table = list(csv.DictReader(f))
        except (OSError, ValueError) as e:
            raise ValueError(f"dirs: {d} is not a finished campaign ({e})") from e
        campaigns.append((str(d), info, table))
    ignore = tuple(f.strip() for f in args.ignore_cell.split(",") if f.strip())
    table = paired.pooled(campaigns, ignore)
    result = paired.comparisons(table, args.policy)
    if not result:
        raise ValueError(f"--policy: {args.policy} is not among the campaigns' policies, or ran alone")
    n = len({r["seed"] for r in table})
    ignored = f"; cell fields ignored: {', '.join(ignore)}" if ignore else ""
    print(f"{n} scenes from {len(campaigns)} campaign(s){ignored}")
    code = {d: (info.get("code") or {}).get("commit") for d, info, _ in campaigns}
    if len(set(code.values())) > 1:  # pooled by their cell's parameters; say so when the code was not one
        named = ", ".join(f"{Path(d).name} {c[:8] if c else 'not recorded'}" for d, c in code.items())
        print(f"note: the campaigns ran different code ({named}) — the same parameters, pooled as one cell")
    print(paired.text(result, args.policy))
    if args.out is not None:
        args.out.write_text(
            json.dumps({"scenes": n, "dirs": [str(d) for d in args.dirs], "code": code, args.policy: result}, indent=1)
        )
        print(f"wrote {args.out}")
    return 0


def run_bound_command(args: argparse.Namespace) -> int:
    from cease_sim.campaign.coverage_bound import BoundParams, bound_table, campaign_bound

    _jobs(args.jobs)
    params = BoundParams(args.every, args.pan_step, args.tilt_step)
    start = time.perf_counter()
    result = campaign_bound(args.dir, params, args.jobs)
    print(bound_table(result))
    print(f"{(time.perf_counter() - start) / 60:.1f} min; wrote {args.dir / 'coverage_bound.json'}")
    return 0


def run_diagnose_command(args: argparse.Namespace) -> int:
    from cease_sim.campaign.explain import explain_campaign, tally_text

    _jobs(args.jobs)
    names = None if args.policies is None else set(_policies(args.policies, extra=("oracle",)))
    start = time.perf_counter()
    result = explain_campaign(args.dir, names, args.jobs)
    print(tally_text(result) or "no run with a moving contact or an SSM violation")
    print(
        f"{len(result['runs'])} runs replayed, {(time.perf_counter() - start) / 60:.1f} min; "
        f"wrote {args.dir / 'diagnosis.json'}"
    )
    return 0

"""``cease bench ssm``: the arm driver's 100 Hz speed and separation monitoring step (directed form) with the depth
points of ``SsmParams.clouds`` — ms per step for clouds of N points (the driver's: the scale and what limits it, with
the stopping time from the speed it allows; ``present stop``: from the present speed, the step before; ``scale
only``: that without the limit), and ms per cloud or SCE message (which part owns each point, the step's
envelopes). In a source tree the step as it was before (``tests/ssm_reference.py``: every
point an envelope of one list, the owners in numpy) is timed in the same run on the same inputs in alternating
order, and the scales and owners compared.

The scene: the arm sweeping joint 1 at up to 1 rad/s; two standing people as the surfaces of 0.4 × 0.3 × 1.7 m boxes
0.5 m and 1.2 m in front of the base, five tracked parts of the nearer one, each cloud point captured 50 ms ago."""

from __future__ import annotations

import argparse
import json
import time
from functools import partial
from typing import Any

import numpy as np

DT = 0.01
PARTS = np.array([[0.5, 0.0, 1.3], [0.45, 0.25, 1.0], [0.4, 0.3, 0.8], [0.45, -0.25, 1.0], [0.5, 0.0, 0.5]])


def register(kinds: argparse._SubParsersAction) -> None:
    bench = kinds.add_parser(
        "ssm", help="the arm driver's SSM step with N cloud points: ms, and against the step before"
    )
    bench.add_argument("--points", default="0,1000,3000,10000", help="comma-separated cloud sizes")
    bench.add_argument("--steps", type=int, default=300, help="timed 10 ms steps per size (default 300)")
    bench.add_argument("--seed", type=int, default=0)
    bench.add_argument("--json", action="store_true", help="print one JSON object")
    bench.set_defaults(run=run_ssm)


def people_cloud(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points on the surfaces of two upright 0.4 × 0.3 × 1.7 m boxes, 0.5 m and 1.2 m in front of the base."""
    half = np.array([0.15, 0.2, 0.85])
    centres = np.array([[0.5 + 0.15, 0.0, 0.85], [1.2 + 0.15, 0.3, 0.85]])
    p = rng.uniform(-1, 1, (n, 3))
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face])  # onto a face
    return centres[rng.integers(0, 2, n)] + p * half


def timed(forms: dict[str, Any], times: dict[str, list[float]], k: int) -> dict[str, Any]:
    """Each of ``forms`` (callables) run once, in alternating order by ``k``; their results."""
    out = {}
    for name in forms if k % 2 else reversed(forms):
        t0 = time.perf_counter()
        out[name] = forms[name]()
        times.setdefault(name, []).append(time.perf_counter() - t0)
    return out


def decide(envelopes: tuple[np.ndarray, ...], points: np.ndarray, captured: np.ndarray, grown: np.ndarray, p: Any):
    """The arm driver's work per cloud or SCE message: each point's owner, the envelopes of the step."""
    from cease_model.ssm import point_owners, with_cloud_points

    owner = point_owners(points, envelopes[0], grown)
    return owner, with_cloud_points(envelopes, points, captured, owner, p.v_unknown)


def owners_only(point_owners: Any, points: np.ndarray, seg: np.ndarray, grown: np.ndarray) -> tuple[Any, None]:
    """The step before's work per cloud: the owners alone (it built the envelopes every step)."""
    return point_owners(points, seg, grown), None


def shipped(cloud: Any, caps: np.ndarray, ahead: np.ndarray, t_s: Any, p: Any) -> float:
    """The arm driver's step as ``SsmMonitor.scale`` takes it in the directed form: the cloud's envelopes now (the
    points captured ``age`` before 0), the directed scale and what limits it (the limit's kind, a table lookup, left
    out); ``t_s`` a ``StopTime`` (the driver's) or a number (the stop from the present speed)."""
    from cease_model.ssm_directed import directed_inputs, directed_limit

    longest = t_s(1.0) if callable(t_s) else t_s
    return directed_limit(*directed_inputs(*cloud.at(0.0), caps, ahead, DT, longest, p), t_s, p).scale


def scale_only(cloud: Any, caps: np.ndarray, ahead: np.ndarray, t_s: float, p: Any) -> float:
    """The same step's scale without what limits it."""
    from cease_model.ssm_directed import directed_inputs, directed_scale

    return directed_scale(*directed_inputs(*cloud.at(0.0), caps, ahead, DT, t_s, p), t_s, p)


def run_ssm(args: argparse.Namespace) -> int:
    from cease_model.arm import load_jaka_zu7
    from cease_model.ssm import SsmParams
    from cease_model.ssm_directed import StopTime

    from .perception_bench import percentiles
    from .references import source_tree_module

    sizes = [int(v) for v in args.points.split(",") if v.strip()]
    if args.steps < 1 or min(sizes, default=-1) < 0:
        raise ValueError(f"--steps/--points: need ≥ 1 step and sizes ≥ 0, got {args.steps}, {args.points!r}")
    arm, p, rng, ref = (
        load_jaka_zu7(),
        SsmParams(directed=True, clouds=True),
        np.random.default_rng(args.seed),
        source_tree_module("ssm_reference"),
    )
    start = np.array([-0.8, 1.3, -1.6, 0.3, -1.57, 0.0])
    seg = np.repeat(PARTS[:, None], 2, axis=1)
    vel = np.repeat(rng.uniform(-0.3, 0.3, (5, 1, 3)), 2, axis=1)
    envelopes = (seg, vel, np.full(5, 0.1), np.full(5, 0.03), np.full(5, 0.1))
    grown = envelopes[2] + p.k_sigma * envelopes[3] + p.explained
    out: dict[str, Any] = {}
    for n in [0, *sizes]:  # the first size warms the kernels up
        points, age = people_cloud(n, rng), np.full(n, 0.05)
        clouds = {"shipped": partial(decide, envelopes, points, -age, grown, p)}
        if ref is not None:
            clouds["reference"] = partial(owners_only, ref.point_owners, points, seg, grown)
        cloud_times: dict[str, list[float]] = {}
        decided = [timed(clouds, cloud_times, k) for k in range(10)][-1]
        owner, cloud = decided["shipped"]
        same_owners = all(np.array_equal(owner, o) for o, _ in decided.values())
        times: dict[str, list[float]] = {}
        differ = limited = 0
        for k in range(args.steps):
            q = start + np.array([0.8 * np.sin(k * DT * 1.25), 0, 0, 0, 0, 0])
            qd = np.array([1.0 * np.cos(k * DT * 1.25), 0, 0, 0, 0, 0])
            caps, ahead = arm.capsules_at(q), arm.capsules_at(q + qd * DT)
            t_s = p.onset + float(np.max(np.abs(qd)) / 4.0)
            forms = {
                "driver": partial(
                    shipped, cloud, caps, ahead, StopTime(p.onset, np.zeros_like(qd), np.abs(qd) / 4.0), p
                )
            }
            forms["present stop"] = partial(shipped, cloud, caps, ahead, t_s, p)
            forms["scale only"] = partial(scale_only, cloud, caps, ahead, t_s, p)
            if ref is not None:
                forms["reference"] = partial(ref.step, envelopes, points, age, owner, caps, ahead, DT, t_s, p)
            scales = timed(forms, times, k)
            differ += len({v for form, v in scales.items() if form != "driver"}) > 1
            limited += scales["driver"] < 1.0
        out[str(n)] = {
            "owned": int((owner >= 0).sum()),
            **{f"{form.replace(' ', '_')}_step_ms": percentiles(t) for form, t in times.items()},
            **{f"{form}_cloud_ms": percentiles(t) for form, t in cloud_times.items()},
            "steps_limited": limited,
            "scales_differing": differ,
            "owners_same": same_owners,
        }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"SSM step with cloud points, {args.steps} steps per size (ms p50 / p99; reference: the step before)")
    for n, f in out.items():
        line = f"  {n:>6s} points ({f['owned']:5d} a part's): step {_pair(f, 'driver_step_ms')}"
        line += f", from the present stop {_pair(f, 'present_stop_step_ms')}"
        line += f", the scale only {_pair(f, 'scale_only_step_ms')}"
        if ref is not None:
            line += f", reference {_pair(f, 'reference_step_ms')}; per cloud {_pair(f, 'shipped_cloud_ms')}"
            line += f", reference {_pair(f, 'reference_cloud_ms')}; scales differing {f['scales_differing']}"
            line += f", owners the same: {f['owners_same']}"
        print(line + f"; speed limited in {f['steps_limited']} steps")
    return 0


def _pair(figures: dict[str, Any], key: str) -> str:
    return f"{figures[key]['p50']:.3f} / {figures[key]['p99']:.3f}"

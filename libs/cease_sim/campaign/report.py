"""The campaign's report: per policy totals and 95 % intervals, per family, calibration, the worst scenes with the
commands that replay them; ``campaign.json``, ``runs.csv`` (one row per scene and policy), ``summary.csv`` and a
text table."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from .metrics import pooled_seconds, seconds_text
from .paired import EVENT_LABELS, comparisons
from .paired import text as paired_text
from .stats import bootstrap, poisson_rate, reliability, wilson
from .track_truth import GUARDS, HAND_KEY, NEAR_KEY, near_text, pooled_near
from .track_truth import pooled as pooled_track_calibration
from .track_truth import text as track_calibration_text

ROW_FIELDS = [
    *("seed", "family", "task", "policy", "contacts_moving", "contact_moving_s", "contacts_stopped"),
    *("contact_stopped_s", "first_contact_s", "min_separation_m", "stopped_s", "held_s", "segments"),
    *("reference_segments", "productivity", "coverage_avg", "replans", "stops", "near_misses_moving"),
    *("near_moving_s", "ssm_violations", "ssm_violation_s", "near_parts", "near_unguarded", "near_hand_parts"),
    *("near_hand_unguarded", "rejected_total", "wall_s"),
]


def rows(scenes: list[dict[str, Any]], runs: list[dict[str, Any]], policies: list[str]) -> list[dict[str, Any]]:
    """One flat row per scene and policy, with the reference run's figures folded in."""
    by = {(r["seed"], r["policy"]): r for r in runs}
    out = []
    for scene in scenes:
        ref = by[(scene["seed"], "reference")]
        for policy in policies:
            r = by[(scene["seed"], policy)]
            out.append(
                {
                    **{k: scene[k] for k in ("seed", "family", "task")},
                    **{k: r[k] for k in ROW_FIELDS if k in r},
                    "policy": policy,
                    "stopped_s": round(max(0.0, r["rest_s"] - ref["rest_s"]), 3),
                    "reference_segments": ref["segments"],
                    "productivity": round(r["segments"] / ref["segments"], 4) if ref["segments"] else None,
                    "coverage_avg": r["coverage"]["Avg"],
                    **near_counts(r),
                }
            )
    return out


def near_counts(run: dict[str, Any]) -> dict[str, int]:
    """A run's near parts' guard (:mod:`.track_truth`) as row fields: ``near_parts``, the part-instants within
    ``NEAR`` of the arm, and ``near_unguarded``, those with no track within ``GUARD``; ``near_hand_…`` the same of
    the hands; none for a run from before each was measured."""
    out = {}
    for prefix, key, _ in GUARDS:
        if key in run:
            out |= {f"{prefix}_parts": int(run[key][0]), f"{prefix}_unguarded": int(run[key][1])}
    return out


def _ci(pair: tuple[float, float]) -> list[float]:
    return [round(pair[0], 4), round(pair[1], 4)]


def policy_summary(table: list[dict[str, Any]], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Totals, per-scene lists and 95 % intervals of one policy's rows (in scene order) and runs."""
    n = len(table)
    col = {k: np.array([r[k] for r in table], float) for k in ("min_separation_m", "coverage_avg", "stopped_s")}
    seg = np.array([r["segments"] for r in runs], float)
    ref = np.array([r["reference_segments"] for r in table], float)
    moving = sum(r["contacts_moving"] for r in table)
    touched = sum(r["contacts_moving"] > 0 for r in table)
    pairs = np.array([p for r in runs for p in r["calibration"]], float).reshape(-1, 2)
    sep = col["min_separation_m"]
    return {
        "contacts_moving": int(moving),
        "contact_moving_s": round(sum(r["contact_moving_s"] for r in table), 3),
        "contacts_stopped": int(sum(r["contacts_stopped"] for r in table)),
        "contact_stopped_s": round(sum(r["contact_stopped_s"] for r in table), 3),
        "contacts_moving_per_scene": round(moving / max(n, 1), 4),
        "contacts_moving_per_scene_ci95": _ci(poisson_rate(moving, n)),
        "scenes_with_moving_contact": int(touched),
        "scenes_with_moving_contact_ci95": _ci(wilson(touched, n)),
        **{k: v for count, seconds, _ in EVENT_LABELS for k, v in event_summary(table, count, seconds).items()},
        "min_separation_m": [round(float(v), 4) for v in sep],
        "separation_quantiles_m": {f"p{q}": round(float(np.percentile(sep, q)), 4) for q in (5, 25, 50)},
        "separation_p5_ci95": _ci(bootstrap((sep,), lambda s: float(np.percentile(s, 5)))),
        "separation_median_ci95": _ci(bootstrap((sep,), np.median)),
        "productivity": round(float(seg.sum() / ref.sum()), 4) if ref.sum() else None,
        "productivity_ci95": _ci(bootstrap((seg, ref), lambda a, b: a.sum() / b.sum() if b.sum() else np.nan)),
        "stopped_s_per_scene": round(float(col["stopped_s"].mean()), 3),
        "held_s_per_scene": round(float(np.mean([r["held_s"] for r in table])), 3),
        "coverage_avg": round(float(col["coverage_avg"].mean()), 4),
        "coverage_avg_ci95": _ci(bootstrap((col["coverage_avg"],), np.mean)),
        "coverage_parts": {
            p: round(float(np.mean([r["coverage"][p] for r in runs])), 4) for p in runs[0]["coverage"] if p != "Avg"
        },
        "replans_per_scene": round(float(np.mean([r["replans"] for r in table])), 2),
        "rejected_messages": int(sum(r.get("rejected_total", 0) for r in runs)),  # by the services, all runs
        "runs_with_rejected": int(sum(r.get("rejected_total", 0) > 0 for r in runs)),
        "calibration": reliability(pairs),
        "brier": round(float(np.mean((pairs[:, 0] - pairs[:, 1]) ** 2)), 4) if len(pairs) else None,
        "near_miss_rate": round(float(pairs[:, 1].mean()), 4) if len(pairs) else None,
        "wall_s_per_scene": round(float(np.mean([r["wall_s"] for r in runs])), 1),
        "track_calibration": pooled_track_calibration(runs),
        NEAR_KEY: pooled_near(runs),
        HAND_KEY: pooled_near(runs, HAND_KEY),
        "ssm_lost_s_per_scene": pooled_seconds(runs, "ssm_lost_s"),
        "mode_s_per_scene": pooled_seconds(runs, "mode_s"),
        "held_by_s_per_scene": pooled_seconds(runs, "held_by_s"),
    }


def event_summary(table: list[dict[str, Any]], count: str, seconds: str) -> dict[str, Any]:
    """Events counted per run (near misses, SSM violations): per scene with an exact Poisson interval, the scenes
    with one, and their seconds per scene with a bootstrap interval; none for rows measured before they were."""
    if not table or any(seconds not in r for r in table):
        return {}
    n = int(sum(r[count] for r in table))
    secs = np.array([r[seconds] for r in table], float)
    return {
        count: n,
        f"{count}_per_scene": round(n / len(table), 4),
        f"{count}_per_scene_ci95": _ci(poisson_rate(n, len(table))),
        f"scenes_with_{count}": int(sum(r[count] > 0 for r in table)),
        f"{seconds}_per_scene": round(float(secs.mean()), 4),
        f"{seconds}_per_scene_ci95": _ci(bootstrap((secs,), np.mean)),
    }


def replay(
    scene: dict[str, Any], policy: str, duration: float, out: Path, params: dict[str, float] | None = None
) -> str:
    """The command that runs one scene again with one policy (and the campaign's setting ``params``)."""
    seed = scene["seed"]
    target = out / "replay" / f"{seed}-{policy}"
    given = "".join(f" --param {k}={v:g}" for k, v in (params or {}).items())
    return (
        f"cease experiment campaign --n 1 --seed {seed} --policies {policy} --duration {duration:g}{given} "
        f"--out {target}"
    )


def build(
    scenes: list[dict[str, Any]], runs: list[dict[str, Any]], policies: list[str], info: dict[str, Any], out: Path
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """``campaign.json``'s content and the flat rows."""
    table = rows(scenes, runs, policies)
    by_run = {(r["seed"], r["policy"]): r for r in runs}
    report: dict[str, Any] = {"scenes": len(scenes), **info, "policies": {}, "families": {}}
    for policy in policies:
        mine = [r for r in table if r["policy"] == policy]
        report["policies"][policy] = policy_summary(mine, [by_run[(r["seed"], policy)] for r in mine])
    for family in sorted({s["family"] for s in scenes}):
        report["families"][family] = {
            policy: {
                "scenes": len(fam := [r for r in table if r["family"] == family and r["policy"] == policy]),
                "coverage_avg": round(float(np.mean([r["coverage_avg"] for r in fam])), 4),
                "contacts_moving": int(sum(r["contacts_moving"] for r in fam)),
                "min_separation_m": round(float(min(r["min_separation_m"] for r in fam)), 4),
            }
            for policy in policies
        }
    worst = sorted(table, key=lambda r: (-r["contact_moving_s"], r["min_separation_m"]))[:10]
    scene_of = {s["seed"]: s for s in scenes}
    report["worst"] = [
        {
            **{k: r[k] for k in ("seed", "family", "policy", "contact_moving_s", "min_separation_m")},
            "file": scene_of[r["seed"]]["file"],
            "replay": replay(
                scene_of[r["seed"]], r["policy"], info["duration_s"], out, info.get("cell", {}).get("params")
            ),
        }
        for r in worst
    ]
    report["paired"] = comparisons(table)  # CEASE against each baseline on the same scenes
    report["scene_list"] = scenes
    return report, table


def write_csv(path: Path, table: list[dict[str, Any]], fields: list[str]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fields, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(table)


def text_table(report: dict[str, Any]) -> str:
    """The per-policy table with 95 % intervals, then CEASE's paired differences to each baseline (if it ran)."""

    def ci(v: list[float] | None, digits: int = 2) -> str:
        if v is None or None in v:
            return "[–]"
        return f"[{v[0]:.{digits}f}, {v[1]:.{digits}f}]"

    def num(v: float | None, spec: str) -> str:
        """A figure, or "–" where no scene gave one (e.g. productivity when the reference did no task)."""
        return "–".rjust(int(spec.split(".")[0] or 0)) if v is None else format(v, spec)

    head = (
        f"{'policy':7s} {'moving contacts/scene':>26s} {'scenes touched':>20s} {'contact s (moving/stopped)':>27s} "
        f"{'sep p5 / p50 (m)':>17s} {'productivity':>22s} {'coverage Avg':>22s}"
    )
    lines = [head]
    for name, p in report["policies"].items():
        q = p["separation_quantiles_m"]
        lines.append(
            f"{name:7s} {p['contacts_moving_per_scene']:7.2f} {ci(p['contacts_moving_per_scene_ci95']):>18s} "
            f"{p['scenes_with_moving_contact']:3d}/{report['scenes']:<3d} "
            f"{ci(p['scenes_with_moving_contact_ci95']):>12s} "
            f"{p['contact_moving_s']:13.2f} / {p['contact_stopped_s']:<11.2f} {num(q['p5'], '8.3f')} / "
            f"{num(q['p50'], '6.3f')} {num(p['productivity'], '6.3f')} {ci(p['productivity_ci95'], 3):>15s} "
            f"{num(p['coverage_avg'], '6.3f')} {ci(p['coverage_avg_ci95'], 3):>15s}"
        )
    for name, p in report["policies"].items():
        for count, seconds, label in EVENT_LABELS:
            if count in p:
                lines.append(
                    f"{name:7s} {label} {p[f'{count}_per_scene']:.2f} / scene "
                    f"{ci(p[f'{count}_per_scene_ci95'])}, {p[f'scenes_with_{count}']} scenes; "
                    f"{p[f'{seconds}_per_scene']:.3f} s / scene "
                    f"{ci(p[f'{seconds}_per_scene_ci95'], 3)}"
                )
    for name, p in report["policies"].items():
        if p.get("track_calibration"):
            lines.append(track_calibration_text(name, p["track_calibration"]))
        if p.get(NEAR_KEY):
            lines.append(near_text(name, p[NEAR_KEY], p.get(HAND_KEY)))
        if p.get("mode_s_per_scene"):
            lines.append(seconds_text(name, "the arm driver's time by mode", p["mode_s_per_scene"]))
        if p.get("held_by_s_per_scene"):
            lines.append(seconds_text(name, "protective stops held the arm, by cause", p["held_by_s_per_scene"]))
        if lost := p.get("ssm_lost_s_per_scene"):
            what = "SSM took while following, by what limited it"
            lines.append(seconds_text(name, what, lost, skip="sigma") + f"; of it σ {lost['sigma']:.2f}")
    if report.get("paired"):
        lines.append(paired_text(report["paired"]))
    return "\n".join(lines)

"""Tuning on a training campaign (issue 15): CEASE on scenes ``seed … seed + n − 1`` (< 10000 only) for every
setting of a parameter grid, scored with the campaign's metrics.

Each setting is ranked by the targets in order: fewest contacts with the arm moving, then productivity ≥ 0.8 of
the no-people reference, then the worst family's visible coverage, then the mean coverage (:func:`rank_key`); the
near misses are reported, not ranked (a productive arm brakes near people more often: the metrics module). Every
setting but the grid's first is also paired scene by scene against the first (:func:`~.paired.paired`: moving
contacts, productivity, coverage, near misses, SSM violations and the near parts' guard with 95 % bootstrap intervals
and sign tests) — list the shipped value first and each row says what changing it did on the same scenes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .paired import interval, paired
from .report import rows as table_rows
from .runner import REFERENCE, Job, run_all
from .scenes import EVALUATION_START, FAMILIES, split, write_scene
from .track_truth import GUARDS, pooled_near

MIN_PRODUCTIVITY = 0.8


def training_scenes(seed: int, n: int) -> range:
    """Scene seeds of a tuning campaign; evaluation seeds (≥ 10000) are refused: nothing is chosen on them."""
    seeds = range(seed, seed + n)
    if n < 1 or split(seeds) != "training":
        raise ValueError(f"--campaign-seed: tuning uses training scenes only (< {EVALUATION_START}), got {seed}+{n}")
    return seeds


def score(runs: list[dict[str, Any]], refs: dict[int, int]) -> dict[str, Any]:
    """A setting's figures over its runs (one per scene): moving contacts, scenes touched, moving near misses and
    their seconds, productivity (segments over the references'), mean visible coverage and per family, and the share
    of the near parts' (and the hands') instants with no track near them (:func:`~.track_truth.pooled_near`; when
    measured)."""
    ref = sum(refs[r["seed"]] for r in runs)
    fam: dict[str, list[float]] = {}
    for r in runs:
        fam.setdefault(FAMILIES[r["seed"] % len(FAMILIES)], []).append(r["coverage"]["Avg"])
    return {
        "contacts_moving": int(sum(r["contacts_moving"] for r in runs)),
        "touched": int(sum(r["contacts_moving"] > 0 for r in runs)),
        "near_misses_moving": int(sum(r["near_misses_moving"] for r in runs)),
        "near_moving_s": round(float(sum(r["near_moving_s"] for r in runs)), 3),
        "ssm_violations": int(sum(r["ssm_violations"] for r in runs)),
        "ssm_violation_s": round(float(sum(r["ssm_violation_s"] for r in runs)), 3),
        "min_separation_m": round(float(min(r["min_separation_m"] for r in runs)), 4),
        "productivity": round(sum(r["segments"] for r in runs) / ref, 4) if ref else None,
        "coverage_avg": round(float(np.mean([r["coverage"]["Avg"] for r in runs])), 4),
        "families": {k: round(float(np.mean(v)), 4) for k, v in sorted(fam.items())},
        **{f"{prefix}_unguarded": g["unguarded"] for prefix, key, _ in GUARDS if (g := pooled_near(runs, key))},
    }


def rank_key(s: dict[str, Any]) -> tuple:
    """Sort key, best first: fewer moving contacts, productive enough, worst family, mean coverage."""
    productive = s["productivity"] is not None and s["productivity"] >= MIN_PRODUCTIVITY
    return (s["contacts_moving"], not productive, -min(s["families"].values()), -s["coverage_avg"])


def sweep_campaign(
    out: Path, seeds: range, grid: list[dict[str, float]], duration: float, jobs: int, show: bool = True
) -> list[dict[str, Any]]:
    """Every setting of ``grid`` with ``cease`` on ``seeds`` (and each scene once with nobody); rows, best first."""
    scenes = [write_scene(out, s, duration) for s in seeds]
    work = [Job(s["seed"], REFERENCE, s["file"], duration) for s in scenes]
    work += [Job(s["seed"], "cease", s["file"], duration, tuple(sorted(g.items()))) for g in grid for s in scenes]
    return setting_rows(scenes, run_all(work, out, jobs, show), grid)


def setting_rows(scenes: list[dict[str, Any]], runs: list[dict[str, Any]], grid: list[dict[str, float]]) -> list[dict]:
    """Each setting's :func:`score` and, but for the first, its pairing against the first; best first. ``runs``:
    the references of ``scenes``, then every setting's runs of them, in that order."""
    n = len(scenes)
    refs = {r["seed"]: r["segments"] for r in runs[:n]}
    names = [f"setting {k}" for k in range(len(grid))]
    mine = [[{**r, "policy": names[k]} for r in runs[n * (k + 1) : n * (k + 2)]] for k in range(len(grid))]
    table = table_rows(scenes, runs[:n] + [r for setting in mine for r in setting], names)
    rows = []
    for k, setting in enumerate(grid):
        row = {"params": setting, **score(mine[k], refs)}
        rows.append(row | ({"paired_vs_first": paired(table, names[k], names[0])} if k else {}))
    return sorted(rows, key=rank_key)


def sweep_line(row: dict[str, Any]) -> str:
    """One printed row of a campaign sweep."""
    fam = " ".join(f"{k} {v:.3f}" for k, v in row["families"].items())
    prod = "–" if row["productivity"] is None else f"{row['productivity']:.3f}"
    line = (
        f"{row['params']}: moving contacts {row['contacts_moving']} ({row['touched']} scenes), near misses "
        f"{row['near_misses_moving']} ({row['near_moving_s']:.2f} s), SSM violations {row['ssm_violations']} "
        f"({row['ssm_violation_s']:.2f} s), productivity {prod}, coverage {row['coverage_avg']:.3f} ({fam})"
    )
    for prefix, _, what in GUARDS:
        if row.get(f"{prefix}_unguarded") is not None:
            line += f", {what} unguarded {100 * row[f'{prefix}_unguarded']:.1f} %"
    if "paired_vs_first" not in row:
        return line
    c = row["paired_vs_first"]
    near = "".join(
        f"; {what} unguarded {interval(c[f'{prefix}_unguarded_gap'], 1, 100)} points"
        for prefix, _, what in GUARDS
        if f"{prefix}_unguarded" in c
    )
    return line + (
        f"\n      against the first setting: productivity {interval(c['productivity'])}, coverage "
        f"{interval(c['coverage_avg'])}{near}; "
        f"scenes touched alone {c['scenes_touched_alone'][0]} vs {c['scenes_touched_alone'][1]} (p "
        f"{c['sign_test_p']:.3f}), with SSM violations {c['ssm_violations_scenes_alone'][0]} vs "
        f"{c['ssm_violations_scenes_alone'][1]} (p {c['ssm_violations_sign_test_p']:.3f})"
    )

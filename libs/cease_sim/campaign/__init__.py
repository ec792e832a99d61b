"""Safety at scale: campaigns of randomized dynamic scenes (issue 15).

:mod:`.scenes` draws the scenes (the distribution and the training / evaluation seed ranges are documented there),
:mod:`.runner` runs every scene with every policy and once with nobody in the cell, :mod:`.metrics` defines what is
measured, :mod:`.report` and :mod:`.plots` write ``campaign.json``, the CSV files, the table and the figures.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from .runner import REFERENCE, Job, cell_overrides, run_all, services_params, source_revision
from .scenes import split, write_scene


def run_campaign(
    out: Path,
    seed: int,
    n: int,
    policies: list[str],
    duration: float,
    jobs: int = 1,
    show: bool = True,
    params: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Scenes ``seed … seed + n − 1`` into ``out/scenes``, each run with ``policies`` (their cell with the setting
    ``params``, :func:`~.runner.cell_overrides`) and once with nobody; writes ``campaign.json``, ``runs.csv``,
    ``summary.csv``, ``table.txt`` and the figures into ``out``; returns the report."""
    from dataclasses import asdict

    from cease_cell.description import CAMPAIGN_SSM, DEFAULT_COOS
    from cease_model.octree import OctreeParams

    from . import plots, report

    seeds = range(seed, seed + n)
    info = {"seeds": [seeds.start, seeds[-1]], "split": split(seeds), "duration_s": duration, "jobs": jobs}
    info["code"] = source_revision()
    cell = {"coos": asdict(DEFAULT_COOS), "ssm": asdict(CAMPAIGN_SSM), "octree_decay_s": OctreeParams().decay_s}
    if params:
        cell_overrides(params)  # an unknown name fails before any run
        cell["params"] = dict(params)
    scenes = [write_scene(out, s, duration) for s in seeds]
    setting = tuple(sorted((params or {}).items()))
    work = [
        Job(s["seed"], p, s["file"], duration, () if p == REFERENCE else setting)
        for s in scenes
        for p in (REFERENCE, *policies)
    ]
    info["cell"] = cell | services_params(work[1])  # what the cell ran with, reported with the result
    started = time.perf_counter()
    runs = run_all(work, out, jobs, show)
    info["elapsed_s"] = round(time.perf_counter() - started, 1)  # the runs, in ``jobs`` processes
    result, table = report.build(scenes, runs, policies, info, out)
    wall = sum(r["wall_s"] for r in runs)
    result["cpu_s_per_scene"] = round(wall / n, 1)
    (out / "campaign.json").write_text(json.dumps(result, indent=1) + "\n")
    report.write_csv(out / "runs.csv", table, report.ROW_FIELDS)
    flat = [
        {"policy": k, **{f: v for f, v in p.items() if not isinstance(v, list | dict)}}
        for k, p in result["policies"].items()
    ]
    report.write_csv(out / "summary.csv", flat, list(flat[0]))
    (out / "table.txt").write_text(report.text_table(result) + "\n")
    result["figures"] = [str(p) for p in plots.figures(result, runs, out)]
    return result

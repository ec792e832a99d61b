"""A finished campaign's incidents explained: every run with a moving contact or an SSM violation replayed with
:func:`.diagnose.diagnose` (the campaign's scenes, duration and setting), each incident classified by mechanism, and
the tally per policy — ``cease experiment diagnose DIR``, written to ``DIR/diagnosis.json``."""

from __future__ import annotations

import csv
import json
from collections import Counter
from pathlib import Path
from typing import Any

from cease_model.parts import PARTS, label_part

from .diagnose import diagnose
from .runner import Job, parallel_map

KINDS = ("contacts", "ssm_violations")  # diagnose's lists of explained incidents, runs.csv's counts of them
COUNTS = {"contacts": "contacts_moving", "ssm_violations": "ssm_violations"}


def incident_jobs(out: Path, policies: set[str] | None = None) -> tuple[list[Job], list[dict[str, Any]]]:
    """The runs of the campaign in ``out`` (``campaign.json``, ``runs.csv``) with a moving contact or an SSM
    violation, of ``policies`` (all when ``None``), as jobs with the campaign's setting, and their rows."""
    try:
        info = json.loads((Path(out) / "campaign.json").read_text())
        with (Path(out) / "runs.csv").open(newline="") as f:
            rows = list(csv.DictReader(f))
    except (OSError, ValueError) as e:
        raise ValueError(f"dir: {out} is not a finished campaign ({e})") from e
    files = {int(s["seed"]): s["file"] for s in info["scene_list"]}
    setting = tuple(sorted(info["cell"].get("params", {}).items()))
    picked = [
        r for r in rows if (policies is None or r["policy"] in policies) and any(int(r[COUNTS[k]]) > 0 for k in KINDS)
    ]
    jobs = [Job(int(r["seed"]), r["policy"], files[int(r["seed"])], float(info["duration_s"]), setting) for r in picked]
    return jobs, picked


def tally(runs: list[dict[str, Any]]) -> dict[str, dict[str, dict[str, Any]]]:
    """Per policy and kind of incident: how many, their seconds, and how many by mechanism and by part name."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for run in runs:
        per = out.setdefault(run["policy"], {k: {"n": 0, "s": 0.0, "why": Counter(), "part": Counter()} for k in KINDS})
        for kind in KINDS:
            for incident in run[kind]:
                t = per[kind]
                t["n"], t["s"] = t["n"] + 1, round(t["s"] + incident["s"], 3)
                t["why"][incident["why"]] += 1
                t["part"][PARTS[int(label_part(incident["part"])[1])]] += 1
    return {
        p: {k: {**t, "why": dict(t["why"]), "part": dict(t["part"])} for k, t in per.items()} for p, per in out.items()
    }


def explain_campaign(out: Path, policies: set[str] | None = None, jobs: int = 1) -> dict[str, Any]:
    """Replay and explain every incident of the campaign in ``out``; ``replayed``: whether each replay found the
    counts ``runs.csv`` holds (not when the code changed since the campaign ran); writes ``out/diagnosis.json``."""
    todo, rows = incident_jobs(out, policies)
    runs = parallel_map(diagnose, [(j,) for j in todo], jobs)
    for run, row in zip(runs, rows, strict=True):
        run["replayed"] = all(len(run[k]) == int(row[COUNTS[k]]) for k in KINDS)
    result = {"runs": runs, "tally": tally(runs), "not_replayed": sum(not r["replayed"] for r in runs)}
    (Path(out) / "diagnosis.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def tally_text(result: dict[str, Any]) -> str:
    """One line per policy and kind: count, seconds, by mechanism, by part; and the replays that differed."""
    lines = []
    for policy, per in result["tally"].items():
        for kind, t in per.items():
            why = ", ".join(f"{k} {v}" for k, v in sorted(t["why"].items()))
            part = ", ".join(f"{k} {v}" for k, v in sorted(t["part"].items()))
            lines.append(f"{policy:7s} {kind.replace('_', ' '):15s} {t['n']:3d} ({t['s']:.2f} s): {why or '–'}; {part}")
    if result["not_replayed"]:
        lines.append(
            f"{result['not_replayed']} replay(s) differed from runs.csv (the code changed since the campaign?)"
        )
    return "\n".join(lines)

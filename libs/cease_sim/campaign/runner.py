"""Running a campaign: every scene with every policy, and each scene once with nobody in the cell (the reference
for productivity and time stopped), in parallel processes; the full loop (planner and watchdog on)."""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from multiprocessing import get_context
from pathlib import Path
from typing import Any

REFERENCE = "reference"  # the run with nobody in the cell (its cameras: the static install)
ORACLE = "oracle"  # CEASE's cell with a tracker that knows the people exactly (:mod:`cease_sim.oracle`): a bound


@dataclass(frozen=True)
class Job:
    """One run: scene ``seed`` from ``file`` with ``policy`` (or :data:`REFERENCE`) for ``duration`` s; ``params``:
    ``(name, value)`` overrides of the cell's ``CoosParams`` or ``Cell`` fields (a sweep's setting)."""

    seed: int
    policy: str
    file: str
    duration: float
    params: tuple[tuple[str, float], ...] = ()


def scalar_cell_fields() -> set[str]:
    """The ``Cell`` fields a ``--param`` may set: those of a number or a flag (the others take tables)."""
    from ..cell import Cell

    return {k for k, f in Cell.__dataclass_fields__.items() if isinstance(f.default, (bool, int, float))}


def cell_overrides(params: dict[str, float]) -> dict[str, Any]:
    """``Cell`` keyword arguments for a sweep setting: ``coos_params`` from ``DEFAULT_COOS`` with its CoosParams
    fields (and its potentials' ``potentials.<field>``) replaced, ``ssm`` from the campaign's
    :data:`~cease_cell.description.CAMPAIGN_SSM` with ``ssm.<field>`` replaced (``ssm.off=1``: none), the tracker's
    ``tracker.<field>``, the arm planner's ``planner.<field>`` (its ``PlannerParams``), the arm driver's watchdog's
    ``watchdog.<field>`` (its ``WatchdogParams``: the CPE gate, the resume), and the ``Cell`` fields (cast
    to their type); an unknown name raises ``ValueError``."""
    from cease_cell.description import CAMPAIGN_SSM, DEFAULT_COOS
    from cease_model.coos import CoosParams
    from cease_model.planning import PlannerParams
    from cease_model.safe_region import PotentialParams
    from cease_model.ssm import SsmParams
    from services.arm_driver.watchdog import WatchdogParams
    from services.tracker.service import TrackerParams

    from ..cell import Cell

    targets = {"tracker.": (TrackerParams, "tracker"), "planner.": (PlannerParams, "planning")}
    targets["watchdog."] = (WatchdogParams, "guard")
    known = {
        "ssm.": {*SsmParams.__dataclass_fields__, "off"},
        "tracker.": set(TrackerParams.__dataclass_fields__),
        "potentials.": set(PotentialParams.__dataclass_fields__),
        "planner.": set(PlannerParams.__dataclass_fields__),
        "watchdog.": set(WatchdogParams.__dataclass_fields__) - {"enabled", "ages"},
    }
    group = {p: {k[len(p) :]: v for k, v in params.items() if k.startswith(p)} for p in known}
    coos, cell = CoosParams.__dataclass_fields__, scalar_cell_fields()
    unknown = [k for k in params if "." not in k and k not in coos and k not in cell]
    unknown += [k for k in params if "." in k and not any(k.startswith(p) for p in known)]
    unknown += [p + k for p, g in group.items() for k in g if k not in known[p]]
    if unknown:
        raise ValueError(f"--param: unknown parameter {unknown[0]!r}")
    out: dict[str, Any] = {k: type(getattr(Cell, k, v))(v) for k, v in params.items() if k in cell}
    for prefix, (cls, name) in targets.items():
        if group[prefix]:
            out[name] = {k: _as_field(cls, prefix, k, v) for k, v in group[prefix].items()}
    ssm = group["ssm."]
    ssm_set = {k: type(getattr(CAMPAIGN_SSM, k))(v) for k, v in ssm.items() if k != "off"}
    out["ssm"] = None if ssm.get("off") else replace(CAMPAIGN_SSM, **ssm_set)
    wanted = {k: type(getattr(DEFAULT_COOS, k))(v) for k, v in params.items() if k in coos}
    pots = DEFAULT_COOS.potentials
    if group["potentials."]:
        wanted["potentials"] = replace(pots, **{k: type(getattr(pots, k))(v) for k, v in group["potentials."].items()})
    return out | ({"coos_params": replace(DEFAULT_COOS, **wanted)} if wanted else {})


def _as_field(cls: type, prefix: str, key: str, value: float) -> float | int | bool:
    """``value`` as the type of ``cls``'s field ``key`` (a whole number for an ``int``, 0 or 1 for a flag)."""
    default = cls.__dataclass_fields__[key].default
    if isinstance(default, bool | int) and value != int(value):
        raise ValueError(f"--param {prefix}{key}: a whole number, got {value}")
    return type(default)(value) if isinstance(default, bool | int) else value


def job_cell(job: Job) -> tuple[Any, Any]:
    """The scene (nobody in it for the reference) and the cell of ``job``: the full loop, the policy's scheduler
    (the static install's for the reference, CEASE's for the oracle), the setting's overrides."""
    from ..cell import Cell
    from ..scenario import load_scenario

    scenario = load_scenario(job.file)
    if job.policy == REFERENCE:
        scenario = replace(scenario, people=())
    policy = {REFERENCE: "static", ORACLE: "cease"}.get(job.policy, job.policy)
    overrides = cell_overrides(dict(job.params))
    return scenario, Cell(scenario, policy, job.seed, planner=True, oracle=job.policy == ORACLE, **overrides)


def services_params(job: Job) -> dict[str, dict[str, Any]]:
    """What ``job``'s tracker, arm planner (with its ``PlannerParams`` and octree), arm driver and watchdog run with:
    their number, flag and text fields, as built for the cell (campaign.json's ``cell``); each rig's detector with
    all its settings (the error model's among them)."""
    from dataclasses import asdict, fields

    from cease_cell import registry
    from cease_cell.builders import arm_driver_params, arm_planner_params, tracker_params

    def scalars(params: Any) -> dict[str, Any]:
        values = {f.name: getattr(params, f.name) for f in fields(params)}
        return {k: v for k, v in values.items() if isinstance(v, bool | int | float | str)}

    a = job_cell(job)[1].assembly
    planner, driver = arm_planner_params(a, "main"), arm_driver_params(a, "main")
    return {
        "tracker": scalars(tracker_params(a, "main")),
        "arm_planner": scalars(planner) | {"planner": scalars(planner.planner), "octree": scalars(planner.octree)},
        "arm_driver": scalars(driver) | {"watchdog": scalars(driver.watchdog)},
        "detectors": {r.name: {r.detector.name: asdict(registry.settings(r.detector))} for r in a.cell.rigs},
    }


def run_job(job: Job) -> dict[str, Any]:
    """One run on the lockstep bus; its metrics (:mod:`.metrics`) with the seed, policy and wall time."""
    from ..avoidance import ContactMetric
    from ..coverage import CoverageMetric, run_lockstep
    from ..human import PARTS
    from .metrics import ProgressMetric, run_summary
    from .ssm_truth import for_cell
    from .track_truth import TrackCalibration

    reference = job.policy == REFERENCE
    scenario, cell = job_cell(job)
    observers: dict[str, Callable] = {"progress": ProgressMetric}
    if not reference:
        n_parts = len(scenario.people) * len(PARTS)
        observers["contact"] = lambda node: ContactMetric(node, scenario, cell.arm)
        observers["coverage"] = lambda node: CoverageMetric(node, n_parts, cell.min_pixels)
        observers["ssm_truth"] = lambda node: for_cell(node, scenario, cell)
        observers["track_truth"] = lambda node: TrackCalibration(node, scenario, n_parts, cell.arm)
    start = time.perf_counter()
    run = run_lockstep(cell, job.duration, observers)
    rejected = rejected_by_service(run.status)
    o = run.observers
    if reference:
        summary = o["progress"].summary()
    else:
        summary = {**run_summary(o["contact"], o["coverage"], o["progress"]), **o["ssm_truth"].summary()}
        summary |= o["track_truth"].summary()
    summary |= {"rejected": rejected, "rejected_total": sum(rejected.values())}
    return {"seed": job.seed, "policy": job.policy, **summary, "wall_s": round(time.perf_counter() - start, 2)}


def rejected_by_service(status: dict[str, dict]) -> dict[str, int]:
    """What each service of a run rejected — malformed input, a handler that failed (a planner's check, a refused
    trajectory) — for those that rejected any: a fault the run's metrics would not show otherwise."""
    return {name: int(s["rejected_total"]) for name, s in status.items() if s.get("rejected_total")}


def source_revision() -> dict[str, Any] | None:
    """The git commit of the source tree this code runs from and whether it has uncommitted changes (campaign.json's
    ``code``, so a result names the code it came from); ``None`` outside a git checkout."""
    import subprocess

    root = Path(__file__).resolve().parents[3]

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, check=True).stdout

    try:
        commit, changes = git("rev-parse", "HEAD").strip(), git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return None
    return {"commit": commit, "dirty": bool(changes.strip())}


def progress_bar(done: int, total: int, started: float) -> str:
    """``[#####.....] done/total runs, elapsed, estimated time left``."""
    elapsed = time.perf_counter() - started
    left = elapsed / done * (total - done) if done else float("nan")
    bar = "#" * (30 * done // total) + "." * (30 - 30 * done // total)
    eta = f"~{left / 60:.1f} min left" if done else "…"
    return f"\r  [{bar}] {done}/{total} runs, {elapsed / 60:.1f} min, {eta}"


def parallel_map(fn: Callable[..., Any], args: list[tuple], workers: int) -> list[Any]:
    """``fn(*a)`` for each of ``args``, in order; in ``workers`` spawned processes when more than one."""
    if workers <= 1 or not args:
        return [fn(*a) for a in args]
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        return list(pool.map(fn, *zip(*args, strict=True)))


def run_all(jobs: list[Job], out: Path, workers: int, show: bool = True) -> list[dict[str, Any]]:
    """Run ``jobs`` (in ``workers`` processes when more than one), writing each result to
    ``out/runs/<seed>-<policy>.json`` as it completes; results in the order of ``jobs``."""
    (out / "runs").mkdir(parents=True, exist_ok=True)
    started, results = time.perf_counter(), {}

    def done(job: Job, result: dict[str, Any]) -> None:
        results[job] = result
        tag = "".join(f"-{k}={v:g}" for k, v in job.params)
        (out / "runs" / f"{job.seed}-{job.policy}{tag}.json").write_text(json.dumps(result) + "\n")
        if show:
            sys.stderr.write(progress_bar(len(results), len(jobs), started))
            sys.stderr.flush()

    if workers <= 1:
        for job in jobs:
            done(job, run_job(job))
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            futures = {pool.submit(run_job, job): job for job in jobs}
            for future in as_completed(futures):
                done(futures[future], future.result())
    if show:
        sys.stderr.write("\n")
    return [results[job] for job in jobs]

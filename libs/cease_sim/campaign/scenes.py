"""The campaign's scene distribution: randomized dynamic scenes of the simulated cell, one scenario file per seed.

A scene is a scenario (``cease/scenario/v1``) drawn from its seed alone (``numpy.random.default_rng([7013, seed])``),
so scene ``s`` is the same in every campaign and for every policy; the cell's own randomness (depth noise) uses the
same seed. **Seed ranges**: scenes ``0 … 9999`` are for training (choosing parameters), scenes from ``10000`` on
for evaluation (reporting); a campaign lies in one of the two ranges.

The cell: the shipped one (two pan-tilt rigs at (0, ±0.45, 0.30) m, 160×120 depth at 30 Hz, the 0.75 m table
x −0.4…0.8 m, y ±1 m), every head starting at the ``static`` install's aims (so ``static`` never moves a servo).
The arm's task (:mod:`.arm_tasks`): a sweep or a pick-and-place loop at drawn heights and speeds, from t = 0.

The family is ``FAMILIES[seed % 5]``, so every five consecutive seeds hold one scene of each:

- ``front_reach``: one person at the front of the table (feet at x 0.75–0.95 m) reaching over it; a second one at a side
  (half the scenes).
- ``side_reach``: one person at a side or beside the base behind a rig's view, reaching; a passer-by (half).
- ``link_hold``: one person who, after the arm started (t ≥ 2 s), puts a hand on the path of some link (a point on
  the axis of Link 2…6 along the task) and holds it still for 2.5–5 s, then reaches like the others; a second
  person at the front reaching (half the scenes).
- ``handover``: two people at the front meeting over the arm's path (the tool's path + 7 cm) every few seconds, the
  second hand 0.2–0.6 s after the first, held 1–2 s (they stand 0.2–0.35 m to either side of the meeting
  point); a passer-by (40 %).
- ``crowd``: three people: one at the front, one at a side or behind a rig, and a passer-by or a link holder.

Nobody touches the arm at t = 0 (a draw with someone within 5 cm of the arm's start pose is drawn again, as one
that leaves a role no stance). Everyone who is not already standing at the table at t = 0 (30 %) walks in from out
of view (3.4 m in front, 3.6 m at the side, 3.2 m behind the base) at a peak walking speed of 1.2–1.8 m/s, leaving
at 0–20 % of the scene.
Passers-by walk along the front (x 1.1–1.6 m) from one side to the other at 1.0–1.6 m/s. At the table people
stop, and from t ≥ 1.5 s reach again and again (pauses 0.3–2 s) with the hand nearer to the target: a point on or
near the arm's path (its links' axes ± 10 cm) or over the table (x −0.3–0.8 m, y ±0.9 m, 10–40 cm up), at least
6 cm up, at a peak hand speed of 0.5–2 m/s (EN ISO 13855's 2 m/s at most; :mod:`.people`), holding 0.2–1.5 s.
The body model has no torso joint: leaning over the table is the whole body up to 5 cm past its edge, so hands
reach about 0.5 m over it. People are 1.6–1.9 m tall.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from cease_model.arm import load_jaka_zu7
from cease_model.policies import static_states

from ..avoidance import people_clearance
from ..scenario import build_scenario
from .arm_tasks import draw_task, link_path_points, tool_path
from .families import FAMILY_BUILDERS, SceneError
from .toml_out import dumps

FAMILIES = ("front_reach", "side_reach", "link_hold", "handover", "crowd")
EVALUATION_START = 10_000  # seeds below are training scenes, from here on evaluation scenes
START_CLEARANCE = 0.05  # m: the least distance from anyone to the arm's start pose at t = 0
SCENE_STREAM = 7013
CELL: dict[str, Any] = {
    "camera": {"width": 160, "height": 120, "fov_h_deg": 72.0, "fov_v_deg": 58.0, "rate_hz": 30.0},
    "rigs": [{"name": "left", "position": [0.0, 0.45, 0.30]}, {"name": "right", "position": [0.0, -0.45, 0.30]}],
    "boxes": [{"name": "table", "min": [-0.4, -1.0, -0.05], "max": [0.8, 1.0, 0.0]}],
}


def split(seeds: range) -> str:
    """``training`` or ``evaluation``; a range across both is refused."""
    if seeds.start < 0:
        raise ValueError(f"--seed: scene seeds are ≥ 0, got {seeds.start}")
    if seeds.start < EVALUATION_START <= seeds[-1]:
        raise ValueError(f"--seed: scenes {seeds.start}…{seeds[-1]} mix training (< {EVALUATION_START}) and evaluation")
    return "training" if seeds.start < EVALUATION_START else "evaluation"


@cache
def _rigs() -> list[dict[str, Any]]:
    """The cell's rigs with the static install's aims as their initial vision states."""
    table = {"name": "rigs", "duration": 1.0, "arm": {"times": [0.0], "waypoints": [[0.0] * 6]}, "people": [], **CELL}
    aims = np.rad2deg(static_states(tuple(r.geometry for r in build_scenario(table, "campaign").rigs)))
    return [{**r, "initial_deg": [round(float(a), 2) for a in aim]} for r, aim in zip(CELL["rigs"], aims, strict=True)]


@cache
def _arm():
    return load_jaka_zu7()


def draw_scene(seed: int, duration: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """Scene ``seed``: its scenario table and what was drawn (family, task, people)."""
    rng = np.random.default_rng([SCENE_STREAM, seed])
    family = FAMILIES[seed % len(FAMILIES)]
    for _ in range(20):  # another task when this one leaves a role no stance or starts touching someone
        kind, task = draw_task(_arm(), rng)
        try:
            people = FAMILY_BUILDERS[family](rng, link_path_points(_arm(), task), tool_path(_arm(), task), duration)
        except SceneError:
            continue
        names = [p.name for p in people]
        table = {
            "name": f"campaign-{seed}",
            "description": f"campaign scene {seed}: {family}, {kind} task, people: {', '.join(names)}",
            "duration": float(duration),
            **CELL,
            "rigs": _rigs(),
            "arm": task,
            "people": [p.table() for p in people],
        }
        if clear_at_start(table):
            break
    else:
        raise ValueError(f"scene {seed}: no task in 20 leaves every role of {family} a stance clear of the arm")
    return table, {"seed": seed, "family": family, "task": kind, "people": names}


def clear_at_start(table: dict[str, Any]) -> bool:
    """Whether everyone in scenario ``table`` is at least ``START_CLEARANCE`` from the arm's start pose at t = 0."""
    scenario = build_scenario(table, "campaign")
    people, _ = scenario.shapes(0.0)
    arm = _arm().capsule_segments(np.asarray(scenario.arm.waypoints[0]))[0]
    return len(people) == 0 or people_clearance(arm, people) >= START_CLEARANCE


def scene_path(out: Path, seed: int) -> Path:
    return out / "scenes" / f"scene-{seed:05d}.toml"


def write_scene(out: Path, seed: int, duration: float) -> dict[str, Any]:
    """Draw scene ``seed`` into ``out/scenes/scene-<seed>.toml``; returns what was drawn and the file."""
    table, drawn = draw_scene(seed, duration)
    path = scene_path(out, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = f"{table['description']}\nDrawn by `cease experiment campaign` (cease_sim.campaign.scenes), seed {seed}."
    path.write_text(dumps(table, header))
    return {**drawn, "file": str(path)}

"""How much visible coverage aiming could buy from a cell's rigs, with hindsight: every sampled frame, each rig's
parts seen from every state of a pan/tilt grid within its servo limits, and the rigs' joint aims chosen to see the
most parts over the run — three ways:

- ``free``: the best aims frame by frame (any jump between frames);
- ``servo``: the best aim trajectories whose every axis moves at most the servo speed between frames (exact dynamic
  programming over the grid; the acceleration limit and the heads' start ignored);
- ``fixed``: the best single aims for the whole run (what a fixed install could see, placed knowing the scene).

No causal policy with these rigs and servos sees more than ``servo`` (up to the grid's resolution); the arm follows
its task as scheduled (no stops for people). A part counts as seen as in the coverage metric
(:mod:`cease_sim.coverage`): some rig sees ≥ ``min_pixels`` of its pixels at or beyond the camera's near range
(noise-free; occlusion by people, arm and boxes included). Coverage ``Avg`` weighs every part alike."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cease_model.raycast import noisy_frame, render_depth
from services.sim_world.rigs import SimRig, sim_rigs
from services.sim_world.service import scene_shapes

from ..human import PARTS
from .runner import parallel_map

MARGIN = np.deg2rad(10.0)  # extra angle of the frustum pre-test (a part far outside the view is not rendered)
SAMPLES = np.linspace(0.0, 1.0, 5)  # points along each capsule's axis for the pre-test
AIMS = ("fixed", "servo", "free")
NO_NOISE = np.zeros((0, 0), np.float32)  # noisy_frame without noise: only its ground-truth counts are used


@dataclass(frozen=True)
class BoundParams:
    every: float = 0.2  # s between sampled frames
    pan_step_deg: float = 15.0
    tilt_step_deg: float = 15.0

    def __post_init__(self) -> None:
        for name in ("every", "pan_step_deg", "tilt_step_deg"):
            if not 0.0 < getattr(self, name) <= 90.0:
                raise ValueError(f"{name}: must be in (0, 90], got {getattr(self, name)}")


def grid_shape(rig: SimRig, params: BoundParams) -> tuple[int, int]:
    """Pan and tilt steps of :func:`aim_grid` (both limits included, steps at most the parameters')."""
    lo, hi = rig.geometry.lower, rig.geometry.upper
    steps = np.deg2rad([params.pan_step_deg, params.tilt_step_deg])
    pans, tilts = (max(2, int(np.ceil((hi[k] - lo[k]) / steps[k] - 1e-9)) + 1) for k in range(2))
    return pans, tilts


def aim_grid(rig: SimRig, params: BoundParams) -> np.ndarray:
    """Vision states ``(G, 2)`` on a grid over the rig's servo limits, pan-major (``grid_shape`` order)."""
    lo, hi = rig.geometry.lower, rig.geometry.upper
    axes = [np.linspace(lo[k], hi[k], n) for k, n in enumerate(grid_shape(rig, params))]
    pan, tilt = np.meshgrid(*axes, indexing="ij")
    return np.stack([pan.ravel(), tilt.ravel()], axis=-1)


def could_see(rig: SimRig, states: np.ndarray, people: np.ndarray) -> np.ndarray:
    """Per state ``(G,)``: some person's capsule comes within the view cone (half the image diagonal + the capsule's
    angular radius + :data:`MARGIN`) — the states worth rendering; the others see no part."""
    if not len(people):
        return np.zeros(len(states), bool)
    cam = rig.camera
    half = np.arctan(np.hypot(cam.width / (2 * cam.fx), cam.height / (2 * cam.fy)))
    rot, centre = rig.geometry.camera_pose(states)  # (G, 3, 3), (G, 3)
    pts = people[:, None, :3] + SAMPLES[None, :, None] * (people[:, None, 3:6] - people[:, None, :3])
    rel = pts.reshape(-1, 3)[None] - centre[:, None]  # (G, M, 3)
    dist = np.maximum(np.linalg.norm(rel, axis=-1), 1e-9)
    cos = np.einsum("gmk,gk->gm", rel, rot[:, :, 0]) / dist
    radius = np.repeat(people[:, 6], len(SAMPLES))[None]
    allowed = half + np.arcsin(np.minimum(1.0, radius / dist)) + MARGIN
    return (np.arccos(np.clip(cos, -1.0, 1.0)) <= allowed).any(axis=1)


def seen_parts(
    rig: SimRig, states: np.ndarray, shapes: tuple, people: np.ndarray, n_parts: int, min_pixels: int
) -> np.ndarray:
    """Per state ``(G, n_parts)``: the part is seen with ≥ ``min_pixels`` pixels, counted as the sim world's ground
    truth counts them (:func:`~cease_model.raycast.noisy_frame`). ``shapes``: the scene
    (:func:`~services.sim_world.service.scene_shapes`); ``people``: its people's capsules (for :func:`could_see`)."""
    out = np.zeros((len(states), n_parts), bool)
    for g in np.flatnonzero(could_see(rig, states, people)):
        rot, centre = rig.geometry.camera_pose(states[g])
        depth, image = render_depth(rig.camera, rot, centre, *shapes, rig.geometry.far)
        counts = np.zeros(n_parts, np.int32)
        noisy_frame(depth, image, NO_NOISE, *rig.camera.depth_noise_factors(), rig.geometry.near, counts, len(PARTS))
        out[g] = counts >= min_pixels
    return out


def joint_score(per_rig: list[np.ndarray]) -> np.ndarray:
    """Parts seen together per joint state ``(G_1, …, G_R)`` (``per_rig``: each rig's :func:`seen_parts`)."""
    if not 1 <= len(per_rig) <= 2:
        raise ValueError(f"rigs: the bound searches the rigs' joint aims, one or two rigs, got {len(per_rig)}")
    if len(per_rig) == 1:
        return per_rig[0].sum(axis=1)
    return (per_rig[0][:, None, :] | per_rig[1][None, :, :]).sum(axis=-1)


def reach_filter(value: np.ndarray, shapes: list[tuple[int, int]], reach: list[tuple[int, int]]) -> np.ndarray:
    """The best ``value`` within reach of each joint state: a maximum over a box of ``±reach`` grid steps per axis
    (``shapes``: each rig's grid ``(pans, tilts)``)."""
    from scipy.ndimage import maximum_filter

    full = value.reshape([n for shape in shapes for n in shape])
    size = [2 * k + 1 for r in reach for k in r]
    return maximum_filter(full, size=size, mode="nearest").reshape(value.shape)


def hindsight_aims(
    scores: list[np.ndarray], shapes: list[tuple[int, int]], reach: list[tuple[int, int]]
) -> dict[str, int]:
    """Parts-frames seen by the three aims of the module docstring from the per-frame :func:`joint_score`."""
    value = scores[0].astype(np.int64)
    for s in scores[1:]:
        value = reach_filter(value, shapes, reach) + s
    return {
        "free": int(sum(int(s.max()) for s in scores)),
        "servo": int(value.max()),
        "fixed": int(np.sum(scores, axis=0).max()),
    }


def coverage_bound(
    scenario: Any,
    rigs: tuple[SimRig, ...],
    arm: Any,
    boxes: np.ndarray,
    min_pixels: int,
    duration: float,
    params: BoundParams = BoundParams(),
    servo_speed: float = np.pi,
) -> dict[str, float]:
    """Coverage ``Avg`` of the ``free``, ``servo`` and ``fixed`` aims over ``duration`` s (``servo_speed`` rad/s per
    axis)."""
    n_parts = len(scenario.people) * len(PARTS)
    grids = [aim_grid(r, params) for r in rigs]
    grid_shapes = [grid_shape(r, params) for r in rigs]
    spacing = [
        (r.geometry.upper - r.geometry.lower) / (np.array(shape) - 1)
        for r, shape in zip(rigs, grid_shapes, strict=True)
    ]
    reach = [tuple(int(k) for k in np.floor(servo_speed * params.every / step + 1e-9)) for step in spacing]
    times = np.arange(0.0, duration, params.every)
    scores = []
    for t in map(float, times):
        shapes, people = scene_shapes(scenario, t, arm, scenario.arm(t)[0], boxes), scenario.shapes(t)[0]
        seen = [seen_parts(r, g, shapes, people, n_parts, min_pixels) for r, g in zip(rigs, grids, strict=True)]
        scores.append(joint_score(seen))
    total = hindsight_aims(scores, grid_shapes, reach)
    return {k: round(v / max(n_parts * len(times), 1), 4) for k, v in total.items()}


def scene_bound(seed: int, file: str, duration: float, params: BoundParams) -> dict[str, Any]:
    """:func:`coverage_bound` of a campaign scene with the cell its pan-tilt policies run (the same rigs as the
    static install's)."""
    from ..cell import Cell
    from ..scenario import load_scenario

    scenario = load_scenario(file)
    cell = Cell(scenario, "cease", seed)
    d = cell.description
    speed = d.coos.servo.speed
    bound = coverage_bound(scenario, sim_rigs(d), cell.arm, d.boxes, cell.min_pixels, duration, params, speed)
    return {"seed": seed, **bound}


def campaign_bound(out: Path, params: BoundParams, jobs: int) -> dict[str, Any]:
    """The bound of every scene of the campaign in ``out`` (its ``campaign.json``) and per family the bound's mean
    ``Avg`` beside each policy's; written to ``out/coverage_bound.json``."""
    path = Path(out) / "campaign.json"
    if not path.is_file():
        raise ValueError(f"campaign: no {path} (run `cease experiment campaign --out {out}` first)")
    report = json.loads(path.read_text())
    scenes, duration = report["scene_list"], float(report["duration_s"])
    args = [(s["seed"], s["file"], duration, params) for s in scenes]
    bounds = parallel_map(scene_bound, args, jobs)
    families: dict[str, dict[str, Any]] = {}
    for scene, bound in zip(scenes, bounds, strict=True):
        fam = families.setdefault(scene["family"], {"scenes": 0, **dict.fromkeys(AIMS, 0.0)})
        fam["scenes"] += 1
        for k in AIMS:
            fam[k] += bound[k]
    for name, fam in families.items():
        fam.update({k: round(fam[k] / fam["scenes"], 4) for k in AIMS})
        fam["policies"] = {p: v["coverage_avg"] for p, v in report["families"].get(name, {}).items()}
    result = {"params": asdict(params), "families": families, "scenes": bounds}
    (Path(out) / "coverage_bound.json").write_text(json.dumps(result, indent=1) + "\n")
    return result


def bound_table(result: dict[str, Any]) -> str:
    """Per family the three aims' coverage, each policy's, and what the ``servo`` aims lead the best baseline by."""
    fams = result["families"]
    policies = sorted({p for f in fams.values() for p in f["policies"]}, key=["static", "fixed", "tcp", "cease"].index)
    lines = ["| family | scenes | " + " | ".join(f"{a} aims" for a in AIMS) + " | " + " | ".join(policies)]
    lines[0] += " | servo aims − best baseline |"
    lines.append("|---" * (len(policies) + len(AIMS) + 3) + "|")
    for name, f in sorted(fams.items()):
        base = [v for p, v in f["policies"].items() if p != "cease"]
        lead = f"{f['servo'] - max(base):+.3f}" if base else "–"
        cells = [f"{f[a]:.3f}" for a in AIMS] + [f"{f['policies'].get(p, float('nan')):.3f}" for p in policies]
        lines.append(f"| {name} | {f['scenes']} | " + " | ".join(cells) + f" | {lead} |")
    return "\n".join(lines)

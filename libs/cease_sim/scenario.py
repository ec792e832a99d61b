"""Scenario files (TOML, schema ``cease/scenario/v1``): people, the arm's joint trajectory, rigs, camera, boxes.

A scenario is chosen by name (``deploy/scenarios/<name>.toml``) or by path. Errors name the field at fault.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from cease_model.camera import PinholeCamera
from cease_model.cell import RIG_PAN_LIMITS, RIG_TILT_LIMITS
from cease_model.rig import RigGeometry
from cease_model.trajectory import ArmTrajectory
from cease_runtime.files import read_toml
from cease_runtime.resources import scenario_path
from cease_runtime.schemas import SchemaError, default_registry

from .human import Person
from .motion import Motion

SCHEMA_ID = "cease/scenario/v1"


@dataclass(frozen=True)
class RigSpec:
    name: str
    geometry: RigGeometry
    initial: np.ndarray


@dataclass(frozen=True)
class Scenario:
    name: str
    duration: float
    camera: PinholeCamera
    rate_hz: float
    noise: bool
    rigs: tuple[RigSpec, ...]
    arm: ArmTrajectory
    boxes: np.ndarray
    box_names: tuple[str, ...]
    people: tuple[Person, ...]
    source: str
    table: dict[str, Any] = field(default_factory=dict, repr=False)  # the file's table (a cell description's defaults)
    _last: list = field(default_factory=lambda: [None], init=False, repr=False, compare=False)  # shapes' newest t

    def shapes(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """All people's capsules ``(N, 7)`` and labels at time ``t`` (read-only: the newest time's are kept for the
        next caller at that time — the metrics of one joint state ask for the same)."""
        last = self._last[0]
        if last is not None and last[0] == t:
            return last[1]
        if not self.people:
            out = np.zeros((0, 7)), np.zeros(0, np.int64)
        else:
            parts = [p.shapes(t, i) for i, p in enumerate(self.people)]
            out = np.concatenate([c for c, _ in parts]), np.concatenate([lab for _, lab in parts])
        for a in out:
            a.flags.writeable = False
        self._last[0] = (t, out)
        return out


def load_scenario(name_or_path: str) -> Scenario:
    """Read, validate and build a scenario; raises ``ValueError`` naming the file and the field."""
    path = scenario_path(name_or_path)
    raw = read_toml(path, "scenario")
    try:
        default_registry().check(SCHEMA_ID, raw)
        return build_scenario(raw, str(path))
    except SchemaError as exc:
        raise ValueError(f"scenario {path}: {exc}") from None


def build_scenario(raw: dict[str, Any], source: str) -> Scenario:
    """A scenario from its (schema-checked) table; semantic errors raise :class:`SchemaError` with the field."""
    cam = raw["camera"]
    camera = PinholeCamera(cam["width"], cam["height"], np.deg2rad(cam["fov_h_deg"]), np.deg2rad(cam["fov_v_deg"]))
    near, far = float(cam.get("near", 0.11)), float(cam.get("far", 3.0))
    if near >= far:
        raise SchemaError("camera.near", f"{near} must be below camera.far {far}")
    rigs = []
    names: set[str] = set()
    for i, r in enumerate(raw["rigs"]):
        if r["name"] in names:
            raise SchemaError(f"rigs.{i}.name", f"duplicate rig name {r['name']!r}")
        names.add(r["name"])
        geom = RigGeometry(
            position=np.array(r["position"], float),
            yaw=np.deg2rad(r.get("yaw_deg", 0.0)),
            pan_limits=RIG_PAN_LIMITS,
            tilt_limits=RIG_TILT_LIMITS,
            fov_h=camera.fov_h,
            fov_v=camera.fov_v,
            near=near,
            far=far,
            camera_offset=np.array([0.02, 0.0, 0.03]),
        )
        initial = np.deg2rad(np.array(r.get("initial_deg", [0.0, 0.0]), float))
        try:
            geom.check_states(initial, "initial")
        except ValueError as exc:
            raise SchemaError(f"rigs.{i}.initial_deg", str(exc)) from None
        rigs.append(RigSpec(r["name"], geom, initial))
    arm = raw["arm"]
    times, waypoints = np.array(arm["times"], float), np.array(arm["waypoints"], float)
    if len(times) != len(waypoints):
        raise SchemaError("arm.waypoints", f"{len(waypoints)} waypoints for {len(times)} times")
    if np.any(np.diff(times) <= 0):
        raise SchemaError("arm.times", f"must be strictly increasing, got {times.tolist()}")
    boxes = raw.get("boxes", [])
    box_arr = np.array([[*b["min"], *b["max"]] for b in boxes], float).reshape(-1, 6)
    for i, b in enumerate(box_arr):
        if np.any(b[:3] >= b[3:]):
            raise SchemaError(f"boxes.{i}.max", "every max coordinate must exceed min")
    people = []
    for i, p in enumerate(raw["people"]):
        field = f"people.{i}"
        arms = {
            side: {
                joint: Motion.from_spec(spec, f"{field}.{side}_arm.{joint}")
                for joint, spec in p.get(f"{side}_arm", {}).items()
            }
            for side in ("right", "left")
        }
        sway = Motion.from_spec(p["sway"], f"{field}.sway", [0.0, 0.0, 0.0]) if "sway" in p else None
        people.append(
            Person(
                p["name"],
                np.array(p["position"], float),
                np.deg2rad(p.get("yaw_deg", 0.0)),
                p.get("height", 1.75),
                sway,
                arms,
            )
        )
    return Scenario(
        name=raw["name"],
        duration=float(raw["duration"]),
        camera=camera,
        rate_hz=float(cam["rate_hz"]),
        noise=bool(cam.get("noise", True)),
        rigs=tuple(rigs),
        arm=ArmTrajectory(times, waypoints, bool(arm.get("loop", True))),
        boxes=box_arr,
        box_names=tuple(b["name"] for b in boxes),
        people=tuple(people),
        source=source,
        table=raw,
    )


def part_centres(scenario: Scenario, t: float, n_parts: int) -> np.ndarray:
    """Every part's centre ``(n_parts, 3)`` at ``t`` (the mean of its capsules' axis end points; NaN for a part
    without capsules)."""
    caps, labels = scenario.shapes(t)
    out = np.full((n_parts, 3), np.nan)
    if not len(labels):
        return out
    order, first, steps, parts, n = _part_rows(labels.tobytes(), n_parts)
    ends = caps[order, :6].reshape(-1, 3)
    sums = ends[first]
    for more, row in steps:  # point by point, as ndarray.mean sums: the same bits
        sums[more] += ends[row]
    out[parts] = sums / n
    return out


@lru_cache(maxsize=64)
def _part_rows(label_bytes: bytes, n_parts: int) -> tuple[np.ndarray, np.ndarray, list, np.ndarray, np.ndarray]:
    """For capsule labels (as bytes) :func:`part_centres`' plan: the capsules' order by part, each part's first
    end-point row, per further step the parts with more end points and their next rows, the parts' indices and their
    end-point counts."""
    labels = np.frombuffer(label_bytes, np.int64)
    order = np.argsort(labels, kind="stable")
    ids, starts, counts = np.unique(labels[order], return_index=True, return_counts=True)
    mine = (ids >= 1) & (ids <= n_parts)
    first, n = 2 * starts[mine], 2 * counts[mine]
    steps = [(j < n, first[j < n] + j) for j in range(1, int(n.max(initial=1)))]
    return order, first, steps, ids[mine] - 1, n[:, None]

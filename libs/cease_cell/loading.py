"""A cell description from a deploy file's tables (already schema-checked), with a scenario's rigs, camera, boxes
and arm task as the defaults of a simulated cell. Errors name the field: ``ValueError("rigs.0.camera.fx: …")``."""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from typing import Any

import numpy as np

from cease_model.coos import CoosParams
from cease_model.parts import DEFAULT_PARTS, Part
from cease_model.trajectory import ArmTrajectory, JointLimits

from . import params
from .description import (
    DEFAULT_ARM_ACCELERATION,
    DEFAULT_ARM_SPEED,
    DEFAULT_CAMERA_OFFSET,
    DEFAULT_COOS,
    ArmDescription,
    Backend,
    CameraDescription,
    CellDescription,
    RigDescription,
)

ARM_KEYS = {"urdf", "backend", "max_speed", "max_acceleration", "task"}
CAMERA_KEYS = {"backend", "width", "height", "rate_hz", "near", "far", "intrinsics", "distortion", "fov_deg", "noise"}


def _backend(kind: str, table: dict[str, Any], reserved: set[str], where: str, default: str) -> Backend:
    settings = {k: v for k, v in table.items() if k not in reserved and k != "backend"}
    return Backend(kind, table.get("backend", default), settings, where)


def _task(raw: dict[str, Any] | None, where: str) -> ArmTrajectory | None:
    if raw is None:
        return None
    times, waypoints = np.array(raw["times"], float), np.array(raw["waypoints"], float)
    if len(times) != len(waypoints):
        raise ValueError(f"{where}.waypoints: {len(waypoints)} waypoints for {len(times)} times")
    if np.any(np.diff(times) <= 0):
        raise ValueError(f"{where}.times: must be strictly increasing, got {times.tolist()}")
    return ArmTrajectory(times, waypoints, bool(raw.get("loop", True)))


def _limit(value: Any, default: float) -> np.ndarray:
    return np.broadcast_to(np.asarray(default if value is None else value, float), (6,)).copy()


def _arm(raw: dict[str, Any], world: dict[str, Any] | None) -> ArmDescription:
    task = _task(raw.get("task"), "arm.task")
    if task is None and world is not None:
        task = _task(world["arm"], "scenario.arm")
    limits = JointLimits(
        _limit(raw.get("max_speed"), DEFAULT_ARM_SPEED), _limit(raw.get("max_acceleration"), DEFAULT_ARM_ACCELERATION)
    )
    backend = _backend("arm", raw, ARM_KEYS, "arm", "sim")
    return ArmDescription(raw.get("urdf", "jaka_zu7"), limits, backend, task)


def _camera(raw: dict[str, Any], world_camera: dict[str, Any], where: str) -> CameraDescription:
    merged = {**world_camera, **raw}
    missing = [k for k in ("width", "height", "rate_hz") if k not in merged]
    if missing:
        raise ValueError(f"{where}.{missing[0]}: required (no scenario camera to take it from)")
    intr = merged.get("intrinsics")
    if intr is None and "fov_deg" not in merged and "fov_h_deg" not in merged:
        raise ValueError(f'{where}.intrinsics: give fx, fy, cx, cy, "device" or fov_deg')
    fov = tuple(merged.get("fov_deg", (merged.get("fov_h_deg", 72.0), merged.get("fov_v_deg", 58.0))))
    near, far = float(merged.get("near", 0.11)), float(merged.get("far", 3.0))
    if near >= far:
        raise ValueError(f"{where}.near: {near} must be below far {far}")
    desc = CameraDescription(
        backend=_backend("camera", raw, CAMERA_KEYS, where, "sim"),
        width=int(merged["width"]),
        height=int(merged["height"]),
        rate_hz=float(merged["rate_hz"]),
        near=near,
        far=far,
        intrinsics=None if intr in (None, "device") else tuple(float(intr[k]) for k in ("fx", "fy", "cx", "cy")),
        distortion=tuple(float(x) for x in merged.get("distortion", ())),
        fov_deg=(float(fov[0]), float(fov[1])),
        noise=bool(merged.get("noise", True)),
    )
    try:
        desc.pinhole  # noqa: B018 (the camera model checks the intrinsics)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return desc


def _rig(raw: dict[str, Any], world: dict[str, Any] | None, where: str) -> RigDescription:
    base = next((r for r in (world or {}).get("rigs", []) if r["name"] == raw["name"]), {})
    merged = {**base, **raw}
    if "position" not in merged:
        raise ValueError(f"{where}.position: required (no scenario rig {raw['name']!r} to take it from)")
    rpy = merged.get("rpy_deg", [0.0, 0.0, merged.get("yaw_deg", 0.0)])
    rig = RigDescription(
        name=raw["name"],
        position=np.array(merged["position"], float),
        rpy=np.deg2rad(np.array(rpy, float)),
        initial=np.deg2rad(np.array(merged.get("initial_deg", [0.0, 0.0]), float)),
        head=_backend("head", raw.get("head", {}), set(), f"{where}.head", "sim"),
        camera=_camera(raw.get("camera", {}), (world or {}).get("camera", {}), f"{where}.camera"),
        detector=_backend("detector", raw.get("detector", {}), set(), f"{where}.detector", "labels"),
        camera_offset=np.array(merged.get("camera_offset", DEFAULT_CAMERA_OFFSET), float),
    )
    try:
        rig.geometry.check_states(rig.initial, "initial")
    except ValueError as exc:
        raise ValueError(f"{where}.initial_deg: {exc}") from None
    return rig


def _rigs(raw: dict[str, Any], world: dict[str, Any] | None) -> tuple[RigDescription, ...]:
    given = list(raw.get("rigs", []))
    names = [r["name"] for r in given]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"rigs: rig {sorted(dup)[0]!r} described twice")
    if world is not None:  # the scenario's rigs, each with what the deploy file says of it
        extra = [n for n in names if n not in {r["name"] for r in world["rigs"]}]
        if extra:
            raise ValueError(f"rigs: {extra[0]!r} is not a rig of the scenario")
        by_name = {r["name"]: r for r in given}
        given = [by_name.get(r["name"], {"name": r["name"]}) for r in world["rigs"]]
    if not given:
        raise ValueError("rigs: a cell needs at least one rig (or a scenario that has them)")
    return tuple(_rig(r, world, f"rigs.{i}") for i, r in enumerate(given))


def _boxes(raw: dict[str, Any], world: dict[str, Any] | None) -> tuple[np.ndarray, tuple[str, ...]]:
    boxes = raw.get("boxes", (world or {}).get("boxes", []))
    arr = np.array([[*b["min"], *b["max"]] for b in boxes], float).reshape(-1, 6)
    for i, b in enumerate(arr):
        if np.any(b[:3] >= b[3:]):
            raise ValueError(f"boxes.{i}.max: every max coordinate must exceed min")
    return arr, tuple(b["name"] for b in boxes)


def _given(part: dict[str, Any], default: Part | None, key: str, fallback: Any) -> Any:
    """A ``[[parts]]`` entry's ``key``, else the paper's part of that name's, else ``fallback``."""
    return part.get(key, getattr(default, key, fallback))


def _parts(raw: dict[str, Any]) -> tuple[Part, ...]:
    if "parts" not in raw:
        return DEFAULT_PARTS
    defaults = {p.name: p for p in DEFAULT_PARTS}
    out = []
    for i, p in enumerate(raw["parts"]):
        given = partial(_given, p, defaults.get(p["name"]))
        offset = given("surface_offset", None)
        if offset is None:
            raise ValueError(f"parts.{i}.surface_offset: required for a part other than the paper's five")
        rest = given("rest_axis", (0.0, 0.0, -1.0))
        extent = float(given("extent", 0.0))
        if not 0.0 <= extent <= 1.5:
            raise ValueError(f"parts.{i}.extent: need 0–1.5 m, got {extent}")
        reach = float(given("reach", 0.0))
        if not 0.0 <= reach <= 3.0:
            raise ValueError(f"parts.{i}.reach: need 0–3 m from the Body's centre (0: no bound), got {reach}")
        length = float(given("length", 0.0))
        if not 0.0 <= length <= 2.0:
            raise ValueError(f"parts.{i}.length: need 0–2 m tip to tip (0: a compact part), got {length}")
        rest_axis = tuple(float(c) for c in rest)
        out.append(Part(p["name"], float(p["radius"]), float(offset), rest_axis, extent, reach, length))
    return tuple(out)


def _coos(raw: dict[str, Any]) -> CoosParams:
    table = dict(raw.get("coos", {}))
    return replace(DEFAULT_COOS, **params.overrides(CoosParams, table, "coos")) if table else DEFAULT_COOS


def cell_description(raw: dict[str, Any], world: dict[str, Any] | None) -> CellDescription:
    """The cell of deploy file table ``raw``; ``world``: the scenario's table of a simulated cell."""
    service_params = {name: dict(t.get("params", {})) for name, t in raw.get("services", {}).items()}
    if "policy" in raw:
        scheduler = service_params.setdefault("scheduler", {})
        if "policy" in scheduler:
            raise ValueError("services.scheduler.params.policy: also given as policy (one source)")
        scheduler["policy"] = raw["policy"]
    people = len(world["people"]) if world is not None else raw.get("people", 1)
    if world is not None and "people" in raw:
        raise ValueError("people: a simulated cell tracks the scenario's people")
    boxes, box_names = _boxes(raw, world)
    return CellDescription(
        cell=raw["cell"],
        arm=_arm(raw.get("arm", {}), world),
        rigs=_rigs(raw, world),
        boxes=boxes,
        box_names=box_names,
        parts=_parts(raw),
        people=max(people, 1),
        coos=_coos(raw),
        params=service_params,
        simulated=world is not None,
    )

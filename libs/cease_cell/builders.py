"""One builder per service of the cell: ``builder(assembly, instance, node) → service``. Parameters come from the
description's ``[services.<name>.params]`` (validated into the service's dataclass) and what the cell fixes."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cease_model.parts import body_reach, limb_links, mirror_groups, part_extents, part_names
from cease_runtime.bus import Node
from services.arm_driver.backend import ArmContext
from services.arm_driver.service import ArmDriver, ArmDriverParams
from services.arm_driver.watchdog import Stream, Watched
from services.arm_planner.service import ArmPlanner, ArmPlannerParams
from services.perception.detectors import DetectorContext
from services.perception.service import Perception, PerceptionParams
from services.scheduler.service import Scheduler, SchedulerParams
from services.servo_driver.service import ServoDriver, ServoDriverParams
from services.tracker.service import Tracker, TrackerParams

from . import registry
from .frames import frame_source

if TYPE_CHECKING:
    from .assembly import Assembly


def watched(a: Assembly, params: ArmDriverParams) -> Watched | None:
    """Every stream of the loop the arm depends on, and every service in it (``None``: no watchdog)."""
    on = params.watchdog.enabled
    if not (a.planner if on is None else on):
        return None
    ages = params.watchdog.ages
    streams = [Stream("tracker", "main", "sces", "cease/sces/v1", ages.sces)]
    for r in a.cell.rig_names:
        streams += [
            Stream("perception", r, "observations", "cease/observations/v1", ages.observations),
            Stream("servo_driver", r, "head_angles", "cease/head_angles/v1", ages.head_angles),
            Stream("scheduler", "main", f"vision_trajectory/{r}", "cease/vision_trajectory/v1", ages.vision_trajectory),
        ]
    if a.planner:
        streams.append(Stream("arm_planner", "main", "status", "cease/planner_status/v1", ages.planner_status))
    if a.heartbeat_hz:  # a hung service: its thread stops turning long before a 10 Hz stream looks old
        # longer handlers: a network per frame; the planner's map handlers and planning thread in one interpreter
        longer = {f"perception/{r.name}": ages.heartbeat_detector for r in a.cell.rigs if r.detector.name != "labels"}
        longer["arm_planner/main"] = ages.heartbeat_planner
        for name in a.required():
            service, inst = name.split("/")
            streams.append(Stream(service, inst, "heartbeat", "cease/heartbeat/v1", longer.get(name, ages.heartbeat)))
    return Watched(tuple(streams), a.required())


def arm_driver_params(a: Assembly, instance: str) -> ArmDriverParams:
    coos, task = a.cell.coos, a.cell.arm.task
    fixed = {"task": None if a.planner else task, "horizon": coos.horizon, "steps": coos.steps}
    fixed["limbs"] = limb_links(a.cell.parts, a.cell.people)
    fixed["extents"] = part_extents(a.cell.parts, a.cell.people)
    fixed["names"] = part_names(a.cell.parts, a.cell.people)
    fixed["boxes"] = a.cell.boxes
    if a.planner:  # SSM's clouds drop what the planner's octree drops
        planner = arm_planner_params(a, instance)
        fixed["paddings"] = (planner.box_padding, planner.self_padding)
    if task is None and not a.planner:
        raise ValueError("arm.task: an arm without a planner needs a task to follow")
    return a.params("arm_driver", ArmDriverParams, **fixed)


def arm_driver(a: Assembly, instance: str, node: Node) -> ArmDriver:
    task = a.cell.arm.task
    params = arm_driver_params(a, instance)
    initial = task.waypoints[0] if task is not None else None
    ctx = ArmContext(a.cell.arm.limits, node.now, initial, params.ssm is not None, node)
    return ArmDriver(node, params, a.arm, registry.create(a.cell.arm.backend, ctx), watched(a, params))


def arm_planner_params(a: Assembly, instance: str) -> ArmPlannerParams:
    task = a.cell.arm.task
    if task is None:
        raise ValueError("arm.task: the arm planner needs the cell's task (arm.task, or a scenario's arm)")
    fixed = {
        "waypoints": task.waypoints,
        "times": task.times,
        "loop": task.loop,
        "limits": a.cell.arm.limits,
        "boxes": a.cell.boxes,
        "planning_thread": a.planning_thread,
    }
    return a.params("arm_planner", ArmPlannerParams, **fixed)


def arm_planner(a: Assembly, instance: str, node: Node) -> ArmPlanner:
    return ArmPlanner(node, arm_planner_params(a, instance), a.arm)


def servo_driver_params(a: Assembly, instance: str) -> ServoDriverParams:
    return a.params("servo_driver", ServoDriverParams, rig=instance)


def servo_driver(a: Assembly, instance: str, node: Node) -> ServoDriver:
    rig = a.cell.rig(instance)
    head = registry.create(rig.head, a.head_context(rig))
    return ServoDriver(node, servo_driver_params(a, instance), head)


def perception_params(a: Assembly, instance: str) -> PerceptionParams:
    rig = a.cell.rig(instance)
    cam = rig.camera.pinhole
    fixed = {
        "rig": instance,
        "geometry": rig.geometry,
        "camera": cam,
        "frames": frame_source(rig),
        "d_max": a.cell.coos.d_max,
    }
    return a.params("perception", PerceptionParams, **fixed)


def perception(a: Assembly, instance: str, node: Node) -> Perception:
    params = perception_params(a, instance)
    names = tuple(p.name for p in a.cell.parts)
    seed = a.seed * 1000 + a.cell.rig_names.index(instance)  # one error-model stream per rig and run
    rig = a.cell.rig(instance)
    offsets, radii = a.cell.part_table("surface_offset"), a.cell.part_table("radius")
    lengths = a.cell.part_table("length")
    ctx = DetectorContext(params.camera, offsets, names, radii, seed, rig.camera.rate_hz, part_length=lengths)
    detector = registry.create(rig.detector, ctx)
    return Perception(node, params, a.arm, a.grids[instance], detector)


def tracker_params(a: Assembly, instance: str) -> TrackerParams:
    c = a.cell.coos
    fixed = {
        "rigs": a.cell.rig_names,
        "part_radius": a.cell.part_table("radius"),
        "rest_axis": {i: np.array(v) for i, v in a.cell.part_table("rest_axis").items()},
        "mirror": mirror_groups(a.cell.parts, a.cell.people),
        "reach": body_reach(a.cell.parts, a.cell.people),
        "a_max": c.a_max,
        "v_max": c.potentials.v_max,
        "d_max": c.d_max,
        "r_p": c.r_p,
        "r_o": c.r_o,
        "margin": c.margin,
    }
    return a.params("tracker", TrackerParams, **fixed)


def tracker(a: Assembly, instance: str, node: Node) -> Tracker:
    return Tracker(node, tracker_params(a, instance), a.arm, a.grids)


def scheduler_params(a: Assembly, instance: str) -> SchedulerParams:
    return a.params("scheduler", SchedulerParams, rigs=a.cell.rig_names, fixed_point=a.fixed_point)


def scheduler(a: Assembly, instance: str, node: Node) -> Scheduler:
    return Scheduler(node, scheduler_params(a, instance), a.arm, a.coos)


def ros2_bridge_params(a: Assembly, instance: str):
    from services.ros2_bridge.service import Ros2BridgeParams

    urdf = "" if a.cell.arm.urdf == "jaka_zu7" else (a.base / a.cell.arm.urdf).read_text()
    rigs = {r.name: r.geometry for r in a.cell.rigs}
    return a.params("ros2_bridge", Ros2BridgeParams, rigs=rigs, urdf=urdf, coos=a.cell.coos)


def ros2_bridge(a: Assembly, instance: str, node: Node) -> object:
    from services.ros2_bridge.service import Ros2Bridge

    return Ros2Bridge(node, ros2_bridge_params(a, instance))


PARAMS = {
    "ros2_bridge": ros2_bridge_params,
    "arm_driver": arm_driver_params,
    "arm_planner": arm_planner_params,
    "servo_driver": servo_driver_params,
    "perception": perception_params,
    "tracker": tracker_params,
    "scheduler": scheduler_params,
}


def check_params(a: Assembly) -> dict[str, object]:
    """Every service's parameters built from the description (errors name the key); a ``[services.<name>]`` table
    of a service the registry does not know, or that takes no parameters, is an error too."""
    from .services import SERVICES

    for name in a.cell.params:
        if name not in SERVICES:
            raise ValueError(f"services.{name}: unknown service (known: {sorted(SERVICES)})")
        if name not in PARAMS and a.cell.params[name]:
            raise ValueError(f"services.{name}.params: {name} takes no parameters")
    return {f"{n}/{i}": PARAMS[n](a, i) for n, i in a.services if n in PARAMS}

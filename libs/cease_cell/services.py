"""The services of a cell by name: their builder, whether they run per rig, whether the arm depends on them, and
their manifest (the keys they subscribe to and publish, with schema and QoS) as ``cease check`` prints it."""

from __future__ import annotations

from dataclasses import dataclass

from .description import CellDescription
from .frames import frame_source


@dataclass(frozen=True)
class Port:
    """A key relative to ``cease/<cell>/`` (``service/instance/topic``; ``*`` for any), its schema and QoS."""

    key: str
    schema: str
    qos: str = "sensor"


@dataclass(frozen=True)
class ServiceEntry:
    builder: str  # "module:function" called as builder(assembly, instance, node)
    per_rig: bool = False  # one instance per rig, named after it
    safety: bool = True  # the arm depends on it: the watchdog requires its liveliness
    simulation: bool = False  # only in a simulated cell


SERVICES: dict[str, ServiceEntry] = {
    "arm_driver": ServiceEntry("cease_cell.builders:arm_driver", safety=False),
    "arm_planner": ServiceEntry("cease_cell.builders:arm_planner"),
    "servo_driver": ServiceEntry("cease_cell.builders:servo_driver", per_rig=True),
    "perception": ServiceEntry("cease_cell.builders:perception", per_rig=True),
    "camera": ServiceEntry("cease_cell.camera_builder:camera", per_rig=True),
    "tracker": ServiceEntry("cease_cell.builders:tracker"),
    "scheduler": ServiceEntry("cease_cell.builders:scheduler"),
    "ros2_bridge": ServiceEntry("cease_cell.builders:ros2_bridge", safety=False),
    "sim_world": ServiceEntry("cease_sim.services:sim_world", simulation=True),
    "metric": ServiceEntry("cease_sim.services:metric", safety=False, simulation=True),
    "recorder": ServiceEntry("cease_sim.services:recorder", safety=False, simulation=True),
    "contacts": ServiceEntry("cease_sim.services:contacts", safety=False, simulation=True),
}


def service_entry(name: str) -> ServiceEntry:
    try:
        return SERVICES[name]
    except KeyError:
        raise ValueError(f"service: unknown service {name!r} (known: {sorted(SERVICES)})") from None


def _cmd(key: str, schema: str) -> Port:
    return Port(key, schema, "command")


def manifest(cell: CellDescription, name: str, instance: str) -> tuple[list[Port], list[Port]]:
    """What ``name``/``instance`` subscribes to and publishes in ``cell`` (inputs resolved from the description)."""
    me = f"{name}/{instance}"
    rigs = cell.rig_names
    joint = _cmd("arm_driver/main/joint_state", "cease/joint_state/v1")
    plan = _cmd("arm_driver/main/arm_plan", "cease/arm_plan/v1")
    sces = Port("tracker/main/sces", "cease/sces/v1")
    if name == "arm_driver":
        ins = [_cmd("arm_planner/main/trajectory", "cease/arm_trajectory/v1"), _cmd("*/*/protective_stop", "")]
        outs = [joint, plan, _cmd(f"{me}/arm_status", "cease/arm_status/v1"), _cmd(f"{me}/watchdog", "")]
        if cell.params.get("arm_driver", {}).get("ssm", {}).get("clouds"):  # SSM from the depth points too
            ins.append(Port("perception/*/obstacle_cloud", "cease/obstacle_cloud/v1"))
        return [*ins, sces], outs
    if name == "arm_planner":
        ins = [Port("perception/*/obstacle_cloud", "cease/obstacle_cloud/v1"), joint, sces]
        ins.append(_cmd("arm_driver/main/arm_status", "cease/arm_status/v1"))
        outs = [_cmd(f"{me}/{t}", "cease/arm_trajectory/v1") for t in ("trajectory", "original")]
        return ins, [*outs, Port(f"{me}/status", "cease/planner_status/v1")]
    if name == "servo_driver":
        ins = [_cmd(f"scheduler/main/vision_trajectory/{instance}", "cease/vision_trajectory/v1")]
        return ins, [Port(f"{me}/head_angles", "cease/head_angles/v1")]
    if name == "perception":
        f = frame_source(cell.rig(instance))
        ins = [Port(f"{f.service}/{f.instance}/{f.topic}", f.schema), Port(f"servo_driver/{instance}/head_angles", "")]
        outs = [Port(f"{me}/{t}", f"cease/{t}/v1") for t in ("observations", "visibility", "obstacle_cloud")]
        return [*ins, joint], outs
    if name == "camera":
        return [], [Port(f"{me}/frame", "cease/rgbd_frame/v1")]
    if name == "tracker":
        ins = [Port(f"perception/*/{t}", f"cease/{t}/v1") for t in ("observations", "visibility")]
        outs = [sces] + [Port(f"{me}/safe_region/{r}", "cease/safe_region/v1") for r in rigs]
        return [*ins, plan], outs
    if name == "scheduler":
        ins = [sces, Port("tracker/main/safe_region/*", "cease/safe_region/v1"), plan]
        ins.append(Port("servo_driver/*/head_angles", "cease/head_angles/v1"))
        return ins, [_cmd(f"{me}/vision_trajectory/{r}", "cease/vision_trajectory/v1") for r in rigs]
    if name == "sim_world":
        outs = [Port(f"{me}/frame/{r}", "cease/frame/v1") for r in rigs]
        return [joint, Port("servo_driver/*/head_truth", "cease/head_truth/v1")], [
            *outs,
            Port(f"{me}/ground_truth", "cease/ground_truth/v1"),
        ]
    if name == "ros2_bridge":
        ins = [joint, sces, Port("servo_driver/*/head_angles", "cease/head_angles/v1")]
        ins += [Port("perception/*/obstacle_cloud", "cease/obstacle_cloud/v1"), _cmd("*/*/protective_stop", "")]
        return ins, [Port("(rmw_zenoh) <domain>/joint_states, tf, cease/sces, cease/obstacles, cease/cpe, …", "CDR")]
    if name == "metric":
        return [Port("sim_world/main/ground_truth", "cease/ground_truth/v1"), sces], []
    if name == "contacts":
        traj = [_cmd(f"arm_planner/main/{t}", "cease/arm_trajectory/v1") for t in ("trajectory", "original")]
        return [joint, *traj, Port("sim_world/main/ground_truth", "cease/ground_truth/v1"), sces], []
    return [Port("**", "")], []  # the recorder listens to the whole cell

"""Builds the services of a simulated cell from a scenario: one factory per service, so the same code serves the
in-process run (all on one transport) and one-service-per-process deployments."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from cease_feetech.bus import FeetechBus
from cease_feetech.head import FeetechHead, HeadCalibration, default_calibration
from cease_feetech.sim_bus import EmulatedHeads, SimulatedBus, wait_for_port
from cease_model.arm import ArmModel, load_jaka_zu7
from cease_model.coos import Coos, CoosParams
from cease_model.policies import working_volume_centre
from cease_model.safe_region import SafeRegionGrid
from cease_model.ssm import SsmParams
from cease_model.trajectory import JointLimits
from cease_runtime.bus import Node
from services.arm_driver.service import ArmDriver, ArmDriverParams
from services.arm_driver.watchdog import Stream, WatchdogParams
from services.arm_planner.service import ArmPlanner, ArmPlannerParams
from services.perception.service import Perception, PerceptionParams
from services.scheduler.service import Scheduler, SchedulerParams
from services.servo_driver.service import ServoDriver, ServoDriverParams
from services.sim_world.service import SimWorld, SimWorldParams
from services.tracker.service import Tracker, TrackerParams

from .head import SimulatedHead
from .human import PART_RADIUS, PARTS, part_label
from .scenario import Scenario

# COOS parameters of the simulated cell, chosen by `cease experiment sweep` (README, "Parameters"): a_max and r_p
TUNED_COOS = CoosParams(a_max=2.0, r_p=0.2)

# the arm near people: half the JAKA Zu7's joint speed, and a moderate acceleration (cobot speed for shared work)
ARM_LIMITS = JointLimits(np.full(6, 1.57), np.full(6, 4.0))

# the watchdog's largest ages (s): a 10 Hz stream may miss one period and a half, a 30 Hz one four frames (perception
# drops frames on a busy machine), the 50 Hz head angles five; each below the 200 ms a stop must take at most
WATCHDOG_AGES = {
    "sces": 0.18,
    "vision_trajectory": 0.18,
    "planner_status": 0.18,
    "observations": 0.15,
    "head_angles": 0.1,
}

# perception: the SCE is the part's centre, the camera sees its front surface (about this much nearer)
SURFACE_OFFSET = {"Body": 0.12, "RA": 0.035, "RH": 0.035, "LA": 0.035, "LH": 0.035}


@dataclass
class Cell:
    """Everything services of one simulated cell share: scenario, arm model, rig geometry and grids."""

    scenario: Scenario
    policy: str = "cease"
    seed: int = 0
    coos_params: CoosParams = TUNED_COOS
    min_pixels: int = 20
    scheduler_hz: float = 10.0
    out: Path = Path("out")
    recording: Path | None = None  # the recorder's .rrd (default: out/<policy>.rrd); see `viewer`
    viewer: bool = False  # the recorder spawns a rerun viewer instead of writing a file
    head: str = "sim"  # "sim": the simulated head; "feetech": the serial driver over emulated buses (real time)
    planner: bool = False  # the arm planner replans around what was seen (else the arm follows the scenario)
    watchdog: bool | None = None  # the arm driver's watchdog (default: on with the planner)
    ssm: SsmParams | None = None  # speed and separation monitoring on the arm driver (ISO/TS 15066)
    planning_thread: bool = False  # the planner plans off its service thread (for real-time deployments)
    arm: ArmModel = field(default_factory=load_jaka_zu7)

    @cached_property
    def rig_names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.scenario.rigs)

    @cached_property
    def grids(self) -> dict[str, SafeRegionGrid]:
        return {r.name: SafeRegionGrid(r.geometry) for r in self.scenario.rigs}

    @cached_property
    def coos(self) -> Coos:
        rigs = tuple(r.geometry for r in self.scenario.rigs)
        return Coos(rigs, tuple(self.grids[n] for n in self.rig_names), self.coos_params)

    def part_table(self, values: dict[str, float]) -> dict[int, float]:
        return {part_label(i, k): values[p] for i in range(len(self.scenario.people)) for k, p in enumerate(PARTS)}

    @cached_property
    def fixed_point(self) -> np.ndarray:
        """The centre of the arm's working volume along one loop of its trajectory (the ``fixed`` baseline's aim)."""
        arm = self.scenario.arm
        t = np.linspace(arm.times[0], arm.times[-1], 50)
        return working_volume_centre(self.arm.capsule_segments(arm(t)))

    def watchdog_params(self) -> WatchdogParams:
        """Every stream of the loop the arm depends on, and every service in it."""
        a = WATCHDOG_AGES
        streams = [Stream("tracker", "main", "sces", "cease/sces/v1", a["sces"])]
        for r in self.rig_names:
            streams += [
                Stream("perception", r, "observations", "cease/observations/v1", a["observations"]),
                Stream("servo_driver", r, "head_angles", "cease/head_angles/v1", a["head_angles"]),
                Stream(
                    "scheduler", "main", f"vision_trajectory/{r}", "cease/vision_trajectory/v1", a["vision_trajectory"]
                ),
            ]
        if self.planner:
            streams.append(Stream("arm_planner", "main", "status", "cease/planner_status/v1", a["planner_status"]))
        required = [f"{name}/{instance}" for name, instance in self.services() if name != "arm_driver"]
        return WatchdogParams(tuple(streams), tuple(required))

    def head_calibration(self, rig: str) -> HeadCalibration:
        g = {r.name: r.geometry for r in self.scenario.rigs}[rig]
        return default_calibration(g.lower, g.upper)

    def bus_link(self, rig: str) -> Path:
        return self.out / f"bus-{rig}"

    def build(self, name: str, instance: str, node: Node) -> object:
        """The service ``name``/``instance`` on ``node``."""
        sc, p = self.scenario, self.coos_params
        if name == "sim_world":
            truth = None
            if self.head == "feetech":
                truth = EmulatedHeads(
                    {
                        r.name: SimulatedBus(self.head_calibration(r.name), r.initial, self.bus_link(r.name))
                        for r in sc.rigs
                    }
                )
            return SimWorld(node, SimWorldParams(sc, self.seed, truth), self.arm)
        if name == "arm_driver":
            scenario = None if self.planner else sc.arm
            watchdog = self.watchdog_params() if (self.planner if self.watchdog is None else self.watchdog) else None
            params = ArmDriverParams(
                sc.arm.waypoints[0],
                ARM_LIMITS,
                scenario,
                horizon=p.horizon,
                steps=p.steps,
                watchdog=watchdog,
                ssm=self.ssm,
            )
            return ArmDriver(node, params, self.arm)
        if name == "arm_planner":
            params = ArmPlannerParams(
                sc.arm.waypoints, sc.arm.times, sc.arm.loop, ARM_LIMITS, sc.boxes, planning_thread=self.planning_thread
            )
            return ArmPlanner(node, params, self.arm)
        rig = {r.name: r for r in sc.rigs}.get(instance)
        if name == "servo_driver" and rig is not None:
            g = rig.geometry
            if self.head == "feetech":
                bus = FeetechBus(wait_for_port(self.bus_link(rig.name)))
                return ServoDriver(node, ServoDriverParams(rig.name), FeetechHead(bus, self.head_calibration(rig.name)))
            return ServoDriver(node, ServoDriverParams(rig.name), SimulatedHead(rig.initial, g.lower, g.upper, p.servo))
        if name == "perception" and rig is not None:
            params = PerceptionParams(
                rig.name,
                rig.geometry,
                sc.camera,
                min_pixels=self.min_pixels,
                d_max=p.d_max,
                surface_offset=self.part_table(SURFACE_OFFSET),
            )
            return Perception(node, params, self.arm, self.grids[rig.name])
        if name == "tracker":
            params = TrackerParams(
                self.rig_names, self.part_table(PART_RADIUS), a_max=p.a_max, v_max=p.potentials.v_max, d_max=p.d_max
            )
            return Tracker(node, params, self.arm, self.grids)
        if name == "scheduler":
            params = SchedulerParams(self.rig_names, self.policy, self.scheduler_hz, self.fixed_point)
            return Scheduler(node, params, self.arm, self.coos)
        if name == "metric":
            from .coverage import CoverageMetric

            return CoverageMetric(node, len(sc.people) * len(PARTS), self.min_pixels, self.out / "metric.json")
        if name == "recorder":
            from .recording import Recorder

            if self.viewer:
                return Recorder(node, self, None)
            path = self.recording or self.out / f"{self.policy}.rrd"
            path.parent.mkdir(parents=True, exist_ok=True)
            return Recorder(node, self, path)
        raise ValueError(f"service: unknown service {name!r} / instance {instance!r}")

    def services(self) -> list[tuple[str, str]]:
        """Every (service, instance) of the cell, in start order."""
        rigs = [(s, r) for s in ("servo_driver", "perception") for r in self.rig_names]
        planner = [("arm_planner", "main")] if self.planner else []
        return [
            ("arm_driver", "main"),
            *rigs,
            ("tracker", "main"),
            ("scheduler", "main"),
            *planner,
            ("sim_world", "main"),
        ]

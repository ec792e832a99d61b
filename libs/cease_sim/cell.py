"""A simulated cell for the in-process experiments: a scenario (the world) + the cell description it implies (its
rigs, camera, boxes and the arm's task, with the ``sim`` backends) + the services of the same registry a deployment
uses (:mod:`cease_cell`). Options of the experiments (policy, planner, SSM, …) become the description's parameters.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from cease_cell.assembly import Assembly
from cease_cell.description import DEFAULT_COOS, CellDescription
from cease_cell.loading import cell_description
from cease_model.coos import CoosParams
from cease_model.ssm import SsmParams
from cease_runtime.bus import Node

from .scenario import Scenario


@dataclass
class Cell:
    """Everything services of one simulated cell share: scenario, description, arm model, rig geometry and grids."""

    scenario: Scenario
    policy: str = "cease"
    seed: int = 0
    coos_params: CoosParams = DEFAULT_COOS
    min_pixels: int = 20
    error_model: bool = True  # the labels detector through the detector error model (False: the perfect detector)
    scheduler_hz: float = 10.0
    out: Path = Path("out")
    recording: Path | None = None  # the recorder's .rrd (default: out/<policy>.rrd); see `viewer`
    viewer: bool = False  # the recorder spawns a rerun viewer instead of writing a file
    planner: bool = False  # the arm planner replans around what was seen (else the arm follows the scenario)
    watchdog: bool | None = None  # the arm driver's watchdog (default: on with the planner)
    guard: dict[str, float] = field(default_factory=dict)  # the watchdog's WatchdogParams set (its CPE gate, resume)
    ssm: SsmParams | None = None  # speed and separation monitoring on the arm driver (ISO/TS 15066)
    planning_thread: bool = False  # the planner plans off its service thread (for real-time deployments)
    oracle: bool = False  # the tracker knows the people exactly (:mod:`.oracle`): a bound, not a policy
    tracker: dict[str, float] = field(default_factory=dict)  # the tracker's parameters set (deploy file's names)
    planning: dict[str, float] = field(default_factory=dict)  # the arm planner's PlannerParams set (its margins)

    def deploy_table(self) -> dict[str, Any]:
        """The deploy-file tables this cell amounts to (what ``cease check`` would show for it)."""
        services: dict[str, dict[str, Any]] = {
            "scheduler": {"params": {"policy": self.policy, "rate_hz": self.scheduler_hz}},
            "arm_driver": {
                "params": {"watchdog": self.guard | ({} if self.watchdog is None else {"enabled": self.watchdog})}
            },
            "tracker": {"params": dict(self.tracker)},
        }
        if self.planning:
            services["arm_planner"] = {"params": {"planner": dict(self.planning)}}
        if self.ssm is not None:
            services["arm_driver"]["params"]["ssm"] = dict(self.ssm.__dict__)
        rigs = [
            {
                "name": r.name,
                "detector": {"backend": "labels", "min_pixels": self.min_pixels, "error_model": self.error_model},
            }
            for r in self.scenario.rigs
        ]
        return {"cell": "sim", "rigs": rigs, "services": services}

    @cached_property
    def description(self) -> CellDescription:
        from dataclasses import replace

        return replace(cell_description(self.deploy_table(), self.scenario.table), coos=self.coos_params)

    @cached_property
    def assembly(self) -> Assembly:
        options = {"recording": self.recording, "viewer": self.viewer}
        return Assembly(
            self.description,
            tuple(self.services()),
            world=self.scenario,
            seed=self.seed,
            out=self.out,
            planning_thread=self.planning_thread,
            options=options,
        )

    @property
    def arm(self):
        return self.assembly.arm

    @property
    def rig_names(self) -> tuple[str, ...]:
        return self.description.rig_names

    @property
    def grids(self):
        return self.assembly.grids

    @property
    def coos(self):
        return self.assembly.coos

    @property
    def fixed_point(self):
        return self.assembly.fixed_point

    def build(self, name: str, instance: str, node: Node) -> object:
        """The service ``name``/``instance`` on ``node`` (the tracker: the oracle's, with ``oracle``)."""
        if self.oracle and name == "tracker":
            from .oracle import oracle_tracker

            return oracle_tracker(self.assembly, instance, node)
        return self.assembly.build(name, instance, node)

    def services(self) -> list[tuple[str, str]]:
        """Every (service, instance) of the cell, in start order."""
        names = tuple(r.name for r in self.scenario.rigs)
        rigs = [(s, r) for s in ("servo_driver", "perception") for r in names]
        planner = [("arm_planner", "main")] if self.planner else []
        return [
            ("arm_driver", "main"),
            *rigs,
            ("tracker", "main"),
            ("scheduler", "main"),
            *planner,
            ("sim_world", "main"),
        ]

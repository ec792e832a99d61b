"""Services built from a cell description: one builder per service, the same for every transport (a deployment's
one service per process, the lockstep experiments' whole cell in one process). Backends come from the registry;
simulation code is imported only when a ``sim`` backend or a simulation service is named.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from cease_model.arm import ArmModel, load_jaka_zu7
from cease_model.coos import Coos
from cease_model.policies import working_volume_centre
from cease_model.safe_region import SafeRegionGrid
from cease_runtime import grid_cache
from cease_runtime.bus import Node

from . import params, registry
from .description import CellDescription, RigDescription
from .services import SERVICES, service_entry


@dataclass(frozen=True)
class HeadContext:
    """What a head backend's factory gets besides its settings: the rig, the servo limits and the deploy file's
    folder (relative ports and calibration files)."""

    rig: RigDescription
    servo: Any
    base: Path


@dataclass
class Assembly:
    """A cell description with the services of a deployment (``(name, instance)`` in start order) and, for a
    simulated cell, its world (a :class:`cease_sim.scenario.Scenario`)."""

    cell: CellDescription
    services: tuple[tuple[str, str], ...]
    base: Path = Path(".")
    world: Any = None
    seed: int = 0
    out: Path = Path("out")
    planning_thread: bool = False
    heartbeat_hz: float = 0.0  # every service's ``@heartbeat`` rate, watched by the arm's watchdog (0: none)
    options: dict[str, Any] = field(default_factory=dict)  # simulation services' extras (recording path, viewer)

    @cached_property
    def arm(self) -> ArmModel:
        urdf = self.cell.arm.urdf
        if urdf == "jaka_zu7":
            return load_jaka_zu7()
        try:
            return ArmModel((self.base / urdf).read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"arm.urdf: {exc}") from None

    @cached_property
    def grids(self) -> dict[str, SafeRegionGrid]:
        grid_cache.install()  # the grids' neighbourhoods from the on-disk cache (built once per machine)
        return {r.name: SafeRegionGrid(r.geometry) for r in self.cell.rigs}

    @cached_property
    def coos(self) -> Coos:
        names = self.cell.rig_names
        rigs, grids = tuple(self.cell.rig(n).geometry for n in names), tuple(self.grids[n] for n in names)
        return Coos(rigs, grids, self.cell.coos, rest=self.fixed_point)

    @property
    def planner(self) -> bool:
        return any(name == "arm_planner" for name, _ in self.services)

    @cached_property
    def fixed_point(self) -> np.ndarray:
        """The centre of the arm's working volume along one loop of its task (the ``fixed`` baseline's aim)."""
        task = self.cell.arm.task
        if task is None:
            return np.array([0.3, 0.0, 0.2])  # no task: a point in front of the base at table height
        t = np.linspace(task.times[0], task.times[-1], 50)
        return working_volume_centre(self.arm.capsule_segments(task(t)))

    def params(self, service: str, cls: type, **fixed: Any) -> Any:
        """``service``'s parameter dataclass from ``[services.<service>.params]`` and what the cell fixes."""
        return params.build(cls, self.cell.params.get(service, {}), f"services.{service}.params", **fixed)

    def head_context(self, rig: RigDescription) -> HeadContext:
        return HeadContext(rig, self.cell.coos.servo, self.base)

    def required(self) -> tuple[str, ...]:
        """The services the arm depends on (their liveliness is watched)."""
        return tuple(f"{n}/{i}" for n, i in self.services if SERVICES[n].safety)

    def build(self, name: str, instance: str, node: Node) -> object:
        """The service ``name``/``instance`` on ``node``."""
        entry = service_entry(name)
        if entry.per_rig:
            self.cell.rig(instance)
        return registry.load(entry.builder)(self, instance, node)

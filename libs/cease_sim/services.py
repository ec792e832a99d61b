"""The simulation's services, built from a cell description and its world (a scenario): the sim world (people,
ray-cast cameras, emulated Feetech buses where a rig's head says ``emulate``), the coverage metric, the recorder."""

from __future__ import annotations

from pathlib import Path

from cease_cell import registry
from cease_cell.assembly import Assembly
from cease_runtime.bus import Node
from services.sim_world.rigs import sim_rigs
from services.sim_world.service import SimWorld, SimWorldParams


def _world(a: Assembly):
    if a.world is None:
        raise ValueError("scenario: a simulation service needs the deploy file's scenario (the simulated world)")
    return a.world


def _emulated_heads(a: Assembly):
    """Emulated buses for the rigs whose Feetech head the sim world emulates (``None``: none)."""
    from cease_feetech.head import head_calibration
    from cease_feetech.sim_bus import EmulatedHeads, SimulatedBus

    buses = {}
    for rig in a.cell.rigs:
        if rig.head.name != "feetech":
            continue
        settings = registry.settings(rig.head)
        if settings.emulate:
            ctx = a.head_context(rig)
            buses[rig.name] = SimulatedBus(head_calibration(settings, ctx), rig.initial, Path(ctx.base / settings.port))
    return EmulatedHeads(buses) if buses else None


def sim_world(a: Assembly, instance: str, node: Node) -> SimWorld:
    params = SimWorldParams(_world(a), sim_rigs(a.cell), a.cell.boxes, a.seed, _emulated_heads(a))
    return SimWorld(node, params, a.arm)


def min_pixels(a: Assembly) -> int:
    """The ``labels`` detector's K (the coverage metric counts a part seen with as many pixels)."""
    ks = {registry.settings(r.detector).min_pixels for r in a.cell.rigs if r.detector.name == "labels"}
    return ks.pop() if len(ks) == 1 else 20


def metric(a: Assembly, instance: str, node: Node) -> object:
    from .coverage import CoverageMetric

    return CoverageMetric(node, a.cell.people * len(a.cell.parts), min_pixels(a), a.out / "metric.json")


def recorder(a: Assembly, instance: str, node: Node) -> object:
    from .recording import Recorder

    if a.options.get("viewer"):
        return Recorder(node, a, None)
    path = a.options.get("recording") or a.out / f"{a.cell.params.get('scheduler', {}).get('policy', 'cease')}.rrd"
    path.parent.mkdir(parents=True, exist_ok=True)
    return Recorder(node, a, path)


def contacts(a: Assembly, instance: str, node: Node) -> object:
    """The arm's clearance to the people, contacts and the planner's events (``out/contacts.json`` on close)."""
    from .avoidance import ContactMetric

    return ContactMetric(node, _world(a), a.arm, min_pixels=min_pixels(a), out=a.out / "contacts.json")

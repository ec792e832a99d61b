"""The temporal-coverage experiment (paper Table I) on the in-process lockstep bus.

A part counts as observed in a frame when some camera sees at least ``min_pixels`` of its pixels (noise-free
labels, occlusion included; the same threshold perception needs for a measurement). The Body's pixels include its
person's head and legs (a pose detector finds the hips from the legs), which the simulated detector does not measure
it by (the torso). Coverage = observed frames / frames; Avg = mean over the five parts.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cease_runtime.bus import Message, Node
from cease_runtime.lockstep import LockstepTransport

from .cell import Cell
from .human import PARTS


@dataclass
class CoverageRun:
    """Results of one policy's run."""

    coverage: dict[str, float]
    frames: int
    detected: dict[str, float] = field(default_factory=dict)
    cpe_t: list[float] = field(default_factory=list)
    cpe: list[float] = field(default_factory=list)
    wall_s: float = 0.0
    sim_s: float = 0.0
    status: dict[str, dict] = field(default_factory=dict)

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


class CoverageMetric:
    """Counts, per tracked part, the frames in which any camera sees it (ground truth from the sim world).
    With ``out``, :meth:`close` writes the summary there as JSON (the metric service of a deployment)."""

    def __init__(self, node: Node, n_parts: int, min_pixels: int, out: Path | None = None) -> None:
        self.out = out
        self.observed = np.zeros(n_parts, np.int64)
        self.frames = 0
        self.min_pixels = min_pixels
        self.cpe_t: list[float] = []
        self.cpe: list[float] = []
        self.detected: set[tuple[int, int]] = set()  # (frame stamp, part id) some rig's detector reported
        node.subscribe("sim_world", "main", "ground_truth", "cease/ground_truth/v1", self.on_truth)
        node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        node.subscribe("perception", "*", "observations", "cease/observations/v1", self.on_observations)
        self.node = node

    def on_observations(self, msg: Message) -> None:
        stamp = msg.body["frame_stamp_ns"]
        self.detected.update((stamp, int(i)) for i in msg.body["ids"].tolist())

    def on_truth(self, msg: Message) -> None:
        counts = msg.body["counts"]
        if counts.shape[1] != len(self.observed):
            raise ValueError(f"counts: {counts.shape[1]} parts, expected {len(self.observed)}")
        self.observed += (counts >= self.min_pixels).any(axis=0)
        self.frames += 1

    def on_sces(self, msg: Message) -> None:
        self.cpe_t.append(msg.stamp_ns * 1e-9)
        self.cpe.append(float(msg.body["cpe_total"]))

    def coverage(self) -> dict[str, float]:
        """Visible coverage (the paper's: some camera sees ≥ ``min_pixels`` of the part) per part, averaged over
        people, and Avg."""
        return coverage_table(self.observed, self.frames)

    def detected_coverage(self) -> dict[str, float]:
        """Detected coverage: the frames in which some rig's detector reported the part (misses, and false
        detections under its id, as the detector error model makes them)."""
        counts = np.zeros(len(self.observed), np.int64)
        for _, pid in self.detected:
            if 1 <= pid <= len(counts):
                counts[pid - 1] += 1
        return coverage_table(np.minimum(counts, self.frames), self.frames)

    def close(self) -> None:
        if self.out is not None:
            self.out.parent.mkdir(parents=True, exist_ok=True)
            summary = {"coverage": self.coverage(), "detected": self.detected_coverage(), "frames": self.frames}
            summary |= {"cpe_t": self.cpe_t, "cpe": self.cpe}
            self.out.write_text(json.dumps(summary) + "\n")


def coverage_table(counts: np.ndarray, frames: int) -> dict[str, float]:
    """Per part type the share of ``frames`` its parts were seen (``counts`` per part, people in order) and ``Avg``."""
    per_part = counts.reshape(-1, len(PARTS)).mean(axis=0) / max(frames, 1)
    result = {p: round(float(c), 4) for p, c in zip(PARTS, per_part, strict=True)}
    result["Avg"] = round(float(np.mean(per_part)), 4)
    return result


@dataclass
class LockstepRun:
    """A cell run on the lockstep bus: the observers' objects, every service's status and the wall time."""

    observers: dict[str, object]
    status: dict[str, dict]
    wall_s: float


def run_lockstep(
    cell: Cell,
    duration: float,
    observers: dict[str, Callable[[Node], object]],
    progress: Callable[[float], None] | None = None,
) -> LockstepRun:
    """Build the cell's services on one lockstep bus with ``observers`` (name → factory of an object on its own
    node), run ``duration`` simulated seconds and close what has a ``close``."""
    transport = LockstepTransport()
    nodes = {}
    for name, instance in cell.services():
        node = Node(transport, "sim", name, instance)
        cell.build(name, instance, node)
        nodes[f"{name}/{instance}"] = node
    built = {name: make(Node(transport, "sim", "experiment", name)) for name, make in observers.items()}
    t_wall = time.perf_counter()
    last = [0.0]

    def advance(t: float) -> None:
        if progress is not None and t - last[0] >= 0.5:
            last[0] = t
            progress(t)

    transport.run_until(duration, advance)
    wall = time.perf_counter() - t_wall
    for obj in built.values():
        close = getattr(obj, "close", None)
        if close is not None:
            close()
    return LockstepRun(built, {k: n.status.as_dict() for k, n in nodes.items()}, wall)


def run_coverage(
    cell: Cell,
    duration: float,
    record: Path | None = None,
    progress: Callable[[float], None] | None = None,
) -> CoverageRun:
    """Run the cell for ``duration`` simulated seconds; ``record``: write a rerun recording there."""
    n_parts = len(cell.scenario.people) * len(PARTS)
    observers: dict[str, Callable[[Node], object]] = {
        "metric": lambda node: CoverageMetric(node, n_parts, cell.min_pixels)
    }
    if record is not None:
        from .recording import Recorder  # rerun: imported only to record

        observers["recorder"] = lambda node: Recorder(node, cell.assembly, record)
    run = run_lockstep(cell, duration, observers, progress)
    metric = run.observers["metric"]
    return CoverageRun(
        metric.coverage(),
        metric.frames,
        metric.detected_coverage(),
        metric.cpe_t,
        metric.cpe,
        run.wall_s,
        duration,
        run.status,
    )

"""Why a campaign run touched a person, came too near one or lost coverage: per frame, which rig had each part in its
frustum, saw it (≥ ``min_pixels``), detected it, and what the tracker and the arm did before each contact.

Each moving contact is classified by the touching part over the ``window`` before it began — and each violation of
the protective separation judged against the truth (:mod:`.ssm_truth`) by the part that limited the truth's speed
scale when it began:

- ``out_of_view``: its centre never in a camera's frustum and never seen (the cameras looked elsewhere);
- ``occluded``: in a frustum but never seen (the arm or another person in front, or too few pixels);
- ``detector``: seen but never detected (the error model's misses);
- ``tracker``: detected, but no track — of any label: the planner and SSM keep away from every SCE, whoever's —
  within ``track_error`` m of the part when the contact began (gating, lag; a track of the part's mirror label on
  it, ``nearest_track``, is a left/right swap of identities, not a hand left unguarded);
- ``reaction``: seen, detected and tracked, yet hit (the planner, the CPE gate or the driver reacted too late).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cease_runtime.bus import Message, Node, QoS

from ..scenario import Scenario, part_centres


@dataclass
class TraceMetric:
    """Per ground-truth frame: part in some frustum / seen / detected; the tracker's SCEs; the arm's status."""

    node: Node
    scenario: Scenario
    rigs: tuple  # RigGeometry per rig, in ``names`` order
    names: tuple[str, ...]
    n_parts: int
    min_pixels: int = 20
    angles: dict[str, np.ndarray] = field(default_factory=dict)
    frames: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)  # (t, in frustum, seen)
    detected: dict[int, set[int]] = field(default_factory=dict)  # frame stamp (ns) → part ids
    tracks: list[tuple[float, dict[int, tuple[np.ndarray, float]]]] = field(default_factory=list)  # (t, id → (x, u))
    events: list[tuple[float, str]] = field(default_factory=list)
    joints: list[tuple[float, np.ndarray]] = field(default_factory=list)

    def __post_init__(self) -> None:
        n = self.node
        n.subscribe("sim_world", "main", "ground_truth", "cease/ground_truth/v1", self.on_truth)
        n.subscribe("servo_driver", "*", "head_angles", "cease/head_angles/v1", self.on_angles)
        n.subscribe("perception", "*", "observations", "cease/observations/v1", self.on_observations)
        n.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        n.subscribe("arm_planner", "main", "trajectory", "cease/arm_trajectory/v1", self.on_trajectory, QoS.COMMAND)
        n.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND)

    def on_joint_state(self, msg: Message) -> None:
        self.joints.append((msg.stamp_ns * 1e-9, np.asarray(msg.body["q"], float)))

    def on_angles(self, msg: Message) -> None:
        self.angles[msg.body["rig"]] = np.asarray(msg.body["angles"], float)

    def on_truth(self, msg: Message) -> None:
        t = msg.stamp_ns * 1e-9
        centres = part_centres(self.scenario, t, self.n_parts)
        inside = np.zeros(self.n_parts, bool)
        for rig, name in zip(self.rigs, self.names, strict=True):
            if name in self.angles:
                inside |= rig.in_frustum(self.angles[name][None], centres[None])[0]
        self.frames.append((t, inside, (msg.body["counts"] >= self.min_pixels).any(axis=0)))

    def on_observations(self, msg: Message) -> None:
        self.detected.setdefault(int(msg.body["frame_stamp_ns"]), set()).update(msg.body["ids"].tolist())

    def on_sces(self, msg: Message) -> None:
        b = msg.body
        entry = {int(i): (np.asarray(x), float(u)) for i, x, u in zip(b["ids"], b["x"], b["u"], strict=True)}
        self.tracks.append((msg.stamp_ns * 1e-9, entry))

    def on_trajectory(self, msg: Message) -> None:
        self.events.append((msg.stamp_ns * 1e-9, msg.body["kind"]))

    def shares(self) -> dict[str, float]:
        """Part-frames out of every frustum / in one but not seen / seen, over the run."""
        inside = np.array([f[1] for f in self.frames])
        seen = np.array([f[2] for f in self.frames])
        return {
            "out_of_view": round(float((~inside & ~seen).mean()), 3),
            "in_view_unseen": round(float((inside & ~seen).mean()), 3),
            "seen": round(float(seen.mean()), 3),
        }

    def explain(self, t0: float, part: int, window: float, track_error: float) -> dict[str, Any]:
        """The mechanism of a contact of part ``part`` (1-based id) beginning at ``t0``."""
        k = part - 1
        frames = [f for f in self.frames if t0 - window <= f[0] <= t0]
        inside = np.array([f[1][k] for f in frames], bool)
        seen = np.array([f[2][k] for f in frames], bool)
        det = [part in self.detected.get(round(f[0] * 1e9), set()) for f in frames]
        last = [e for e in self.tracks if e[0] <= t0]
        truth = part_centres(self.scenario, t0, self.n_parts)[k]
        tracks = last[-1][1] if last else {}
        gaps = {i: float(np.linalg.norm(x - truth)) for i, (x, _) in tracks.items()}
        err, u = gaps.get(part, np.inf), tracks[part][1] if part in tracks else 0.0
        nearest = min(gaps, key=gaps.__getitem__, default=-1)
        first_seen = next((f[0] for f, s in zip(frames, seen, strict=True) if s), None)
        reacted = [f"{k}@{t - t0:+.2f}" for t, k in self.events if t0 - window <= t <= t0 + 0.3 and k != "original"]
        if not (inside | seen).any():  # the centre out of every frustum and no pixel of it seen
            why = "out_of_view"
        elif not seen.any():
            why = "occluded"
        elif not any(det):
            why = "detector"
        elif gaps.get(nearest, np.inf) >= track_error:
            why = "tracker"
        else:
            why = "reaction"
        return {
            "t": round(t0, 2),
            "part": part,
            "why": why,
            "in_view": round(float(inside.mean()), 2) if len(frames) else 0.0,
            "seen": round(float(seen.mean()), 2) if len(frames) else 0.0,
            "detected": round(float(np.mean(det)), 2) if det else 0.0,
            "first_seen_before_s": None if first_seen is None else round(t0 - first_seen, 2),
            "track_error_m": round(err, 3) if np.isfinite(err) else None,  # None: no track of the part
            "nearest_track": nearest,
            "nearest_track_m": round(gaps[nearest], 3) if nearest in gaps else None,
            "u": round(u, 3),
            "planner": reacted,
        }


def touching_part(scenario: Scenario, arm: Any, t: float, q: np.ndarray) -> int:
    """The id of the body part nearest to the arm's links at ``t`` (the one a contact there touches; a head or a
    leg counts as its person's Body)."""
    from cease_model.geometry import segment_segment_distance
    from cease_model.parts import REST_LABEL, part_label

    caps, labels = scenario.shapes(t)
    links = arm.capsule_segments(q[None])[0]
    a, b = links[:, None, :3], links[:, None, 3:6]
    dist = segment_segment_distance(a, b, caps[None, :, :3], caps[None, :, 3:6]) - links[:, None, 6] - caps[None, :, 6]
    label = int(labels[int(np.argmin(dist.min(axis=0)))])
    return part_label(label - REST_LABEL, 0) if label >= REST_LABEL else label


def diagnose(job: Any, window: float = 1.5, track_error: float = 0.15) -> dict[str, Any]:
    """Run ``job`` (:class:`.runner.Job`) with :class:`TraceMetric`: its summary, the view shares, and each moving
    contact and each SSM violation explained (:meth:`TraceMetric.explain`)."""
    from ..avoidance import ContactMetric
    from ..coverage import CoverageMetric, run_lockstep
    from ..human import PARTS
    from .metrics import ProgressMetric, run_summary
    from .runner import job_cell
    from .ssm_truth import for_cell

    scenario, cell = job_cell(job)
    n_parts = len(scenario.people) * len(PARTS)
    observers = {
        "progress": ProgressMetric,
        "contact": lambda node: ContactMetric(node, scenario, cell.arm),
        "coverage": lambda node: CoverageMetric(node, n_parts, cell.min_pixels),
        "trace": lambda node: TraceMetric(node, scenario, cell.coos.rigs, tuple(cell.rig_names), n_parts),
        "ssm_truth": lambda node: for_cell(node, scenario, cell),
    }
    o = run_lockstep(cell, job.duration, observers).observers
    summary = run_summary(o["contact"], o["coverage"], o["progress"])
    trace = o["trace"]
    clearance = np.array([c for _, c in o["contact"].clearance])
    moving = np.array(o["contact"].moving, bool)
    edges = np.diff(np.r_[0, (clearance < 0).astype(int), 0])
    explained = []
    for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        if moving[a:b].any():
            t0, q = trace.joints[a]
            part = touching_part(scenario, cell.arm, t0, q)
            explained.append(trace.explain(t0, part, window, track_error) | {"s": round((b - a) * 0.01, 2)})
    violations = [
        trace.explain(t0, part, window, track_error) | {"s": s} for t0, part, s in o["ssm_truth"].violations()
    ]
    keep = ("contacts_moving", "min_separation_m", "segments", "held_s", "coverage")
    return {
        "seed": job.seed,
        "policy": job.policy,
        **{k: summary[k] for k in keep},
        "view": trace.shares(),
        "contacts": explained,
        "ssm_violations": violations,
    }

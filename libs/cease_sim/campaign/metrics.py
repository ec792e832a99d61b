"""Per-scene, per-policy metrics of a campaign run (ground truth from the simulator, at the arm driver's 100 Hz).

- **Contacts**: a contact is a maximal run of joint states with a negative clearance between a link capsule and a
  body capsule. It is *moving* when the arm moved (some joint faster than 0.01 rad/s) in any state of it, else
  *stopped* (a person touching an arm at rest). ``contact_moving_s`` / ``contact_stopped_s``: the time in contact
  with the arm moving / at rest (of all contacts).
- **Near misses**: maximal runs with the clearance below ``NEAR_MISS_M`` (5 cm; contacts included) in which the
  arm moved; ``near_moving_s``: the time within 5 cm with the arm moving. Not all failures: "moving" includes an
  arm braking while a person comes at it, which SSM allows — the oracle, the most productive, has the most.
- **Minimum separation**: the smallest clearance over the run (m, negative: overlap).
- **Time stopped**: the time the arm rests beyond what the same scene's task rests with nobody in the cell
  (``rest_s − reference rest_s``, at least 0); ``held_s``: the time a protective stop holds it (the watchdog).
- **Productivity**: task segments completed (the planner's segment counter) over those completed in the same
  scene with no people (the reference run), for the same duration.
- **The driver's time by mode** (``mode_s``, from its ``arm_status``): ``follow`` (a trajectory, its rests and its
  end included), ``held`` (a protective stop holds it, braking included: ``held_s``), ``braking`` (still braking
  after the stop released it) and ``waiting`` (holding with no stop: for the planner's next
  trajectory); ``held_by_s``: the held time by cause (``arm_status``' ``held_<cause>_s``: the backend's fault, stale
  inputs or a service gone, the CPE gate, the resume wait, another service's stop; ``watchdog.hold_cause``).
- **What SSM took**: the arm driver's own account (``arm_status``' ``ssm_lost_<kind>_s``): Σ (1 − speed scale) dt
  while the arm followed a moving path (eq. 1's scale), by what limited the scale (a part, a limb, a part's depth
  points, an unmonitored point), and the standard deviations' share of it (``sigma``).
- **Visible coverage**: paper Table I's measure (``CoverageMetric``), Avg over the people's five parts.
- **CPE over time** and its **calibration**: for each tracker message at ``t``, the predicted CPE of the arm's
  plan over the horizon (the driver's ``arm_plan``, 1 s) against whether the clearance fell below 5 cm
  (near miss) in ``[t, t + horizon]``; messages whose horizon passes the end of the run are left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import pairwise
from typing import Any

import numpy as np

from cease_runtime.bus import Message, Node, QoS
from services.arm_driver.service import ArmDriverParams

from ..avoidance import MOVING_RAD_S

NEAR_MISS_M = 0.05
HORIZON_S = ArmDriverParams().horizon  # the arm_plan the tracker scores the CPE on


@dataclass
class ProgressMetric:
    """The arm's progress through its task and its rests: the planner's segment counter, joint speeds, stops."""

    node: Node
    segment: int = 0
    states: int = 0
    resting: int = 0
    t: list[float] = field(default_factory=list)
    status: list[tuple[float, str]] = field(default_factory=list)  # (time, mode: follow, braking, held, waiting)
    ssm_lost: dict[str, float] = field(default_factory=dict)  # the driver's latest ssm_lost_<kind>_s (kind → s)
    held_by: dict[str, float] = field(default_factory=dict)  # the driver's latest held_<cause>_s (cause → s)

    def __post_init__(self) -> None:
        n = self.node
        n.subscribe("arm_planner", "main", "status", "cease/planner_status/v1", self.on_planner)
        n.subscribe("arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND)
        n.subscribe("arm_driver", "main", "arm_status", "cease/arm_status/v1", self.on_status, QoS.COMMAND)

    def on_planner(self, msg: Message) -> None:
        self.segment = max(self.segment, int(msg.body["segment"]))

    def on_joint_state(self, msg: Message) -> None:
        self.t.append(msg.stamp_ns * 1e-9)
        self.states += 1
        self.resting += bool(np.abs(msg.body["qd"]).max() <= MOVING_RAD_S)

    def on_status(self, msg: Message) -> None:
        b = msg.body
        mode = "held" if b["stopped_by"] else {"holding": "waiting"}.get(b["mode"], b["mode"])
        self.status.append((msg.stamp_ns * 1e-9, mode))
        self.ssm_lost = seconds_by(b, "ssm_lost_") or self.ssm_lost
        self.held_by = seconds_by(b, "held_") or self.held_by

    def mode_s(self) -> dict[str, float]:
        """Seconds in each mode, each status until the next (the driver publishes at 10 Hz and on every change)."""
        out: dict[str, float] = {}
        for (t, mode), (t_next, _) in pairwise(self.status):
            out[mode] = out.get(mode, 0.0) + t_next - t
        return {mode: round(s, 3) for mode, s in out.items()}

    @property
    def dt(self) -> float:
        return mean_step(self.t)

    def summary(self) -> dict[str, Any]:
        return {
            "segments": self.segment,
            "rest_s": round(self.resting * self.dt, 3),
            "held_s": (modes := self.mode_s()).get("held", 0.0),
            "mode_s": modes,
            **({"ssm_lost_s": self.ssm_lost} if self.ssm_lost else {}),
            **({"held_by_s": self.held_by} if self.held_by else {}),
        }


def seconds_by(body: dict[str, Any], prefix: str) -> dict[str, float]:
    """``arm_status``' ``<prefix><name>_s`` fields by name (``ssm_lost_``, ``held_``)."""
    return {k[len(prefix) : -2]: v for k, v in body.items() if k.startswith(prefix) and k.endswith("_s")}


def pooled_seconds(runs: list[dict[str, Any]], key: str) -> dict[str, float] | None:
    """The mean per run of the seconds by name in each run's ``key`` (``ssm_lost_s``, ``mode_s``, ``held_by_s``; a
    name a run lacks counts 0); ``None`` unless every run has it (SSM off, or runs made before it was measured)."""
    if not runs or any(key not in r for r in runs):
        return None
    names = dict.fromkeys(name for r in runs for name in r[key])
    return {name: round(float(np.mean([r[key].get(name, 0.0) for r in runs])), 3) for name in names}


def seconds_text(policy: str, what: str, seconds: dict[str, float], skip: str = "") -> str:
    """One line per policy: ``what`` (s / scene) by name, ``skip`` left out."""
    return f"{policy:7s} {what} (s / scene): " + ", ".join(f"{k} {v:.2f}" for k, v in seconds.items() if k != skip)


def mean_step(t: list[float]) -> float:
    """The mean interval of the times ``t`` (the joint states' period; 0 for fewer than two)."""
    return (t[-1] - t[0]) / (len(t) - 1) if len(t) > 1 else 0.0


def episodes(within: np.ndarray, moving: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The maximal runs of ``within``: their first indices and whether the arm moved in any state of each."""
    edges = np.diff(np.r_[0, within.astype(int), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return starts, np.array([moving[a:b].any() for a, b in zip(starts, ends, strict=True)], bool)


def contacts(t: np.ndarray, clearance: np.ndarray, moving: np.ndarray, dt: float) -> dict[str, Any]:
    """Contact and near-miss episodes of a clearance series at times ``t`` with the arm's motion flags (see the
    module docstring), and when the first contact began."""
    touching, near = clearance < 0, clearance < NEAR_MISS_M
    starts, moved = episodes(touching, moving)
    return {
        "contacts_moving": int(moved.sum()),
        "contacts_stopped": int((~moved).sum()),
        "contact_s": round(float(touching.sum() * dt), 3),
        "contact_moving_s": round(float((touching & moving).sum() * dt), 3),
        "contact_stopped_s": round(float((touching & ~moving).sum() * dt), 3),
        "first_contact_s": round(float(t[starts[0]]), 2) if len(starts) else None,
        "near_misses_moving": int(episodes(near, moving)[1].sum()),
        "near_moving_s": round(float((near & moving).sum() * dt), 3),
    }


def calibration_pairs(cpe: list[tuple[float, float]], t: np.ndarray, clearance: np.ndarray) -> list[list[float]]:
    """``[predicted CPE, near miss within the horizon (0/1)]`` per tracker message (see the module docstring)."""
    pairs = []
    for tc, p in cpe:
        if tc + HORIZON_S > t[-1]:
            break
        window = clearance[(t >= tc) & (t <= tc + HORIZON_S)]
        if len(window):
            pairs.append([round(p, 4), int(window.min() < NEAR_MISS_M)])
    return pairs


def run_summary(contact: Any, coverage: Any, progress: ProgressMetric) -> dict[str, Any]:
    """Everything measured in one run with people (``ContactMetric``, ``CoverageMetric``, :class:`ProgressMetric`)."""
    t = np.array([c[0] for c in contact.clearance])
    clearance = np.array([c[1] for c in contact.clearance])
    moving = np.array(contact.moving, bool)
    return {
        **contacts(t, clearance, moving, progress.dt),
        "min_separation_m": round(float(clearance.min()), 4),
        **progress.summary(),
        "coverage": coverage.coverage(),
        "replans": contact.count("replan"),
        "stops": contact.count("stop"),
        "cpe": [[round(tc, 2), round(p, 4)] for tc, p in contact.cpe],
        "calibration": calibration_pairs(contact.cpe, t, clearance),
    }

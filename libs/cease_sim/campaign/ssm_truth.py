"""Speed and separation monitoring judged against the truth: at every 100 Hz joint state, ISO/TS 15066 eq. 1 in its
directed form (:mod:`cease_model.ssm`) from the people's true parts — centres from the scenario, velocities from
their change since the previous joint state, no uncertainty — and the arm's true motion, with no reaction time
(``t_r`` 0: the brake's onset only). The arm *violates* the protective separation when it moves toward some part
faster than that allows (the truth's speed scale below 1): a part speeding up toward it as eq. 1 assumes could
reach it before it stops, even braking at once — whether or not a contact follows. An arm that works nearer people
violates it more often for the same perception (the oracle, the most productive, has more than the cameras)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from cease_model.arm import ArmModel
from cease_model.ssm import SsmParams, limb_envelopes, limb_pairs
from cease_model.ssm_directed import directed_scales, directed_speeds
from cease_runtime.bus import Message, Node, QoS

from ..avoidance import MOVING_RAD_S
from ..scenario import Scenario, part_centres
from .metrics import episodes, mean_step

DT = 0.01  # s: the arm's motion over the next control period (its speed toward each part)
TOLERANCE = 0.05  # a scale this far below 1 counts: the truth's scale is exact, the arm's speed is rounded by steps


@dataclass
class SsmTruthMetric:
    """Per joint state with the arm moving: the truth's directed speed scale; :meth:`summary` the violations."""

    node: Node
    scenario: Scenario
    arm: ArmModel
    ssm: SsmParams
    acceleration: np.ndarray  # the joints' acceleration limits (the driver's brake: T_s from the present speed)
    radius: dict[int, float]  # per part id
    limbs: tuple[tuple[int, int], ...]
    extents: dict[int, tuple[float, float, float]]
    limiting: list[int] = field(default_factory=list)  # per joint state: the part id of a violation there (0: none)
    t: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.node.subscribe(
            "arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND
        )
        self.ids = np.array(sorted(self.radius), int)
        self.radii = np.array([self.radius[int(i)] for i in self.ids])  # aligned with ids
        self.n_parts = int(self.ids.max(initial=0))
        self.last: tuple[float, np.ndarray] | None = None  # the previous joint state's time and true centres

    def scale(self, x: np.ndarray, v: np.ndarray, q: np.ndarray, qd: np.ndarray) -> tuple[float, int]:
        """The truth's directed speed scale for the arm at ``q`` moving at ``qd``, the parts' true centres ``x`` and
        velocities ``v`` by id − 1 (NaN: absent) — 1 where nothing limits it — and the id of the part that limits it
        (0: none; of a limb, its end nearer the arm)."""
        present = np.isfinite(x[self.ids - 1]).all(axis=1) & np.isfinite(v[self.ids - 1]).all(axis=1)
        ids = self.ids[present]
        if not len(ids):
            return 1.0, 0
        zero = np.zeros(len(ids))
        fields = (self.radii[present], zero, zero)  # radius, σ_x, σ_v: the truth is certain
        seg, vel, (r, sx, sv) = limb_envelopes(ids, x[ids - 1], v[ids - 1], fields, self.limbs, self.extents)
        caps, ahead = self.arm.capsules_at(q), self.arm.capsules_at(q + qd * DT)
        d, v_h, v_r = directed_speeds(seg, vel, caps, ahead, DT)
        t_s = self.ssm.onset + float(np.max(np.abs(qd) / self.acceleration))
        scales = directed_scales(d - r, v_h, v_r, sx, sv, t_s, self.ssm)
        row = int(np.argmin(scales))
        scale = float(min(scales[row], 1.0))
        if scale >= 1.0:
            return 1.0, 0
        if row >= len(ids):  # a limb: the end of it nearer the arm
            ends = limb_pairs(ids, self.limbs)[row - len(ids)]
            row = int(ends[np.argmin(d[ends])])
        return scale, int(ids[row])

    def on_joint_state(self, msg: Message) -> None:
        """The parts' true centres now, their velocities since the previous joint state; judged when moving."""
        qd, t = np.asarray(msg.body["qd"], float), msg.stamp_ns * 1e-9
        x = part_centres(self.scenario, t, self.n_parts)
        v = (x - self.last[1]) / max(t - self.last[0], 1e-6) if self.last is not None else np.full_like(x, np.nan)
        self.last = (t, x)
        self.t.append(t)
        moving = bool(np.abs(qd).max() > MOVING_RAD_S)
        scale, part = self.scale(x, v, np.asarray(msg.body["q"], float), qd) if moving else (1.0, 0)
        self.limiting.append(part if scale < 1.0 - TOLERANCE else 0)

    @property
    def violated(self) -> list[bool]:
        """Per joint state: whether the arm violated the protective separation there."""
        return [p > 0 for p in self.limiting]

    def violations(self) -> list[tuple[float, int, float]]:
        """Each violation: its start time, the part that limited the scale then, its duration (s)."""
        edges = np.diff(np.r_[0, np.array(self.violated, int), 0])
        spans = zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
        return [(self.t[a], self.limiting[a], round((b - a) * mean_step(self.t), 3)) for a, b in spans]

    def summary(self) -> dict[str, float | int]:
        """``ssm_violations``: maximal runs of violating joint states; ``ssm_violation_s``: their time."""
        v = np.array(self.violated, bool)
        seconds = round(float(v.sum() * mean_step(self.t)), 3)
        return {"ssm_violations": len(episodes(v, v)[0]), "ssm_violation_s": seconds}


def for_cell(node: Node, scenario: Scenario, cell: Any) -> SsmTruthMetric:
    """The metric for a campaign's :class:`~cease_sim.cell.Cell`: its SSM (the campaign's when it runs without)
    with no reaction time, joint limits, parts and limbs."""
    from cease_cell.description import CAMPAIGN_SSM
    from cease_model.parts import limb_links, part_extents

    d = cell.description
    return SsmTruthMetric(
        node,
        scenario,
        cell.arm,
        replace(cell.ssm or CAMPAIGN_SSM, t_r=0.0),
        np.asarray(d.arm.limits.acceleration, float),
        d.part_table("radius"),
        limb_links(d.parts, d.people),
        part_extents(d.parts, d.people),
    )

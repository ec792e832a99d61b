"""The arm driver's speed and separation monitoring (ISO/TS 15066 §5.5.4; :mod:`cease_model.ssm`, the directed form
:mod:`cease_model.ssm_directed`): the tracked SCEs and the depth points it keeps, the speed scale they allow the
arm's next step, and what limits it — the answer to "why is the arm slow": the envelope that sets the scale (a part,
a limb, a part's own depth points or an unmonitored point), its separation, and the arm's time SSM took by what
limited it, of which its standard deviations took how much (``arm_status``'s ``ssm_*`` fields)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cease_model.ssm import (
    CloudEnvelopes,
    SsmParams,
    limb_envelopes,
    nearest_envelope,
    point_owners,
    separation,
    speed_scale,
    with_cloud_points,
)
from cease_model.ssm_directed import LIMITS, SsmLimit, StopTime, directed_inputs, directed_limit, envelope_rows

from .clouds import CloudPoints

NO_LIMIT = SsmLimit(1.0, 1.0, -1, float("inf"))


@dataclass
class SsmLedger:
    """The arm's time SSM took while the arm followed a moving trajectory: Σ (1 − scale) dt with eq. 1's scale at
    each step (before the restart delay and the rise rate, which take more), by the kind of envelope that limited it
    (:data:`~cease_model.ssm_directed.LIMITS`), and the part of it the standard deviations took, Σ (bare − scale) dt
    (:class:`~cease_model.ssm_directed.SsmLimit`)."""

    lost: dict[str, float] = field(default_factory=lambda: dict.fromkeys(LIMITS, 0.0))
    sigma: float = 0.0

    def add(self, limit: SsmLimit, kind: str, dt: float) -> None:
        if kind:
            self.lost[kind] += (1.0 - limit.scale) * dt
            self.sigma += (limit.bare - limit.scale) * dt

    def fields(self) -> dict[str, float]:
        """``arm_status``'s ``ssm_lost_<kind>_s`` and ``ssm_lost_sigma_s``."""
        lost = {f"ssm_lost_{kind}_s": round(s, 3) for kind, s in self.lost.items()}
        return lost | {"ssm_lost_sigma_s": round(self.sigma, 3)}


class SsmMonitor:
    def __init__(
        self,
        p: SsmParams,
        links: tuple[tuple[int, int], ...],
        extents: dict[int, tuple[float, float, float]],
        names: dict[int, str],
        clouds: CloudPoints | None,
        intrusion: float,
    ) -> None:
        """``links``, ``extents``: the limbs and part extents SSM keeps (:func:`~cease_model.ssm.limb_envelopes`);
        ``names``: each part id's name for the reason it reports; ``clouds``: the depth points, if SSM keeps them;
        ``intrusion``: their spheres' radius (:func:`~cease_model.ssm.with_cloud_points`)."""
        self.p, self.links, self.extents, self.names = p, links, extents, names
        self.clouds, self.intrusion = clouds, intrusion
        self.sces: tuple[np.ndarray, ...] = (np.zeros(0, int), *[np.zeros((0, 3))] * 2, *[np.zeros(0)] * 3)
        self.kept = 0  # SCE messages kept (the envelopes are decided once per SCE or cloud)
        self._envelopes: tuple = ((),)  # (what they were decided on, the CloudEnvelopes, their rows)
        self.limit, self.kind, self.ledger = NO_LIMIT, "", SsmLedger()
        self.part = -1  # the standard form's limiting part id (−1: none, or a point)

    def keep_sces(self, b: dict[str, Any]) -> None:
        """Keep each SCE's id, centre, velocity, radius and position and speed standard deviations (the position's
        at least ``sigma_floor``)."""
        for name in ("ids", "v", "radius", "cov"):
            if len(b[name]) != len(b["x"]):
                raise ValueError(f"{name}: {len(b[name])} rows for {len(b['x'])} SCEs")
        sigma = np.sqrt(np.max(np.diagonal(b["cov"][:, [0, 2]], axis1=-2, axis2=-1), axis=-1))
        self.sces = (b["ids"], b["x"], b["v"], b["radius"], np.maximum(sigma[:, 0], self.p.sigma_floor), sigma[:, 1])
        self.kept += 1

    def envelopes(self, now: float) -> tuple[CloudEnvelopes, tuple[np.ndarray, ...]]:
        """The SCEs as envelopes (:func:`~cease_model.ssm.limb_envelopes`) with the fresh cloud points, each a
        part's or unmonitored, and what each row is (:func:`~cease_model.ssm_directed.envelope_rows`); decided once
        per SCE or cloud update (control runs faster than both)."""
        p = self.p
        fresh = self.clouds.fresh(now) if self.clouds is not None else ()
        key = (self.kept, self.clouds.inserted if self.clouds is not None else 0, fresh)
        if self._envelopes[0] != key:
            ids, x, v, *fields = self.sces
            seg, vel, (radius, sigma_x, sigma_v) = limb_envelopes(ids, x, v, tuple(fields), self.links, self.extents)
            points, captured = self.clouds.points(fresh) if self.clouds is not None else (np.zeros((0, 3)), np.zeros(0))
            owners = point_owners(points, seg, radius + p.own_sigma * p.k_sigma * sigma_x + p.explained)
            cloud = with_cloud_points(
                (seg, vel, radius, sigma_x, sigma_v), points, captured, owners, p.v_unknown, self.intrusion
            )
            self._envelopes = (key, cloud, envelope_rows(ids, self.links, owners))
        return self._envelopes[1], self._envelopes[2]

    def scale(self, caps: np.ndarray, ahead: np.ndarray, dt: float, t_s: StopTime, now: float) -> float:
        """The scale SSM allows the arm moving ``caps`` → ``ahead`` (capsules) in ``dt`` at full speed and stopping
        in ``t_s`` at the scale it is given (directed form, :func:`~cease_model.ssm_directed.consistent_scale`; the
        standard form: one ``v_h``, the fastest link point), and what limits it."""
        if self.p.directed:
            cloud, (kinds, _) = self.envelopes(now)
            rows = directed_inputs(*cloud.at(now), caps, ahead, dt, t_s(1.0), self.p)  # within the longest stop's reach
            self.limit = directed_limit(*rows, t_s, self.p)
            self.kind = LIMITS[kinds[self.limit.row]] if self.limit.row >= 0 else ""
            return self.limit.scale
        moved = (ahead[:, :6] - caps[:, :6]).reshape(-1, 2, 3)  # both ends of every link
        speed = float(np.max(np.linalg.norm(moved, axis=-1))) / dt
        fresh = self.clouds.fresh(now) if self.clouds is not None else ()
        points = self.clouds.points(fresh)[0] if fresh else np.zeros((0, 3))
        gap, k = nearest_envelope(self.sces[1], self.sces[3], caps)
        gaps = gap, separation(points, np.full(len(points), self.intrusion), caps)
        target = speed_scale(min(gaps), speed, self.p)
        row = -1 if target >= 1.0 else int(gaps[1] < gaps[0])
        self.limit, self.kind = SsmLimit(target, target, row, min(gaps)), ("", "part", "unmonitored")[row + 1]
        self.part = int(self.sces[0][k]) if row == 0 else -1
        return target

    def account(self, dt: float) -> None:
        """Count the last :meth:`scale`'s limit over ``dt`` (the arm following a trajectory)."""
        self.ledger.add(self.limit, self.kind, dt)

    def reason(self) -> str:
        """What limits the arm, in words: ``person 1 RH``, ``limb person 1 RA–person 1 RH``, ``points of person 1
        RH``, ``unmonitored point`` (any cloud point in the standard form); ``""``."""
        row, kind = self.limit.row, self.kind
        if kind in ("", "unmonitored"):
            return kind.replace("unmonitored", "unmonitored point")
        a, b = self._envelopes[2][1][row] if self.p.directed else (self.part, -1)
        who = "–".join(self.names.get(int(i), f"part {i}") for i in (a, b) if i >= 0)
        return {"part": who, "limb": f"limb {who}", "points": f"points of {who}"}[kind]

    def fields(self) -> dict[str, Any]:
        """``arm_status``'s ``ssm_limit`` (:meth:`reason`), ``ssm_gap_m`` (its separation, when something limits)
        and the ledger's time lost."""
        gap = {"ssm_gap_m": round(self.limit.gap, 4)} if np.isfinite(self.limit.gap) else {}
        return {"ssm_limit": self.reason()[:80], **gap, **self.ledger.fields()}

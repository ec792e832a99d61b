"""The tracker's stated uncertainty judged against the truth: at every SCE message, each tracked part's error in
position and in velocity along each axis, in units of the SCE's own standard deviation there (the diagonal of its
covariance's position and velocity blocks — what SSM's ``k_sigma σ`` margins, eq. 1's ``Z``, take it to be). For a
calibrated tracker the rms is about 1 and ≈ 4.6 % of the axes lie beyond 2σ; above 1 the tracker is surer than it is
right, and SSM's margins are thinner than they claim. Truth as in :mod:`.diagnose` and :mod:`.ssm_truth`: the
scenario's part centres (the mean of a part's capsule axis ends), velocities by their central difference over
±:data:`DT` (the oracle's).

Beside it, how well the parts that matter most are guarded: at the same instants, every part whose centre is within
:data:`NEAR` of the arm (the last joint state's capsules) and whether some track — of any label: SSM and the planner
keep away from every SCE, whoever's — lies within :data:`GUARD` of it, and for those guarded how far the nearest
one is (a distance capped at :data:`GUARD`, not the part's own track's error) — over all parts, and over the hands
alone (:data:`HAND_KEY`: the parts that reach the arm; a torso's or an arm's centre seen in part is tracked off
with a σ to match, and their envelopes in SSM are segments, so the centres' distance overstates what it costs)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cease_model.arm import ArmModel
from cease_model.geometry import capsule_clearance
from cease_model.parts import PARTS, label_part
from cease_runtime.bus import Message, Node, QoS

from ..scenario import Scenario, part_centres

DT = 0.01  # s: the truth's velocity is its centre's change from this long before the SCEs' time to this long after
BEYOND = 2.0  # σ: the share of axes farther off than this is reported (4.6 % for a Gaussian)
FIELDS = ("axes", "x_sq", "x_beyond", "v_sq", "v_beyond")  # per part name: the sums pooled over runs
NEAR = 0.3  # m: a part whose centre is this near the arm's surface is one SSM and the planner must have a track of
GUARD = 0.15  # m: a track this near it guards it (diagnose's ``track_error``)
NEAR_FIELDS = ("parts", "unguarded", "error", "error_sq")  # sums; error: a guarded part's distance to its nearest track
NEAR_KEY, HAND_KEY = "near_arm_tracking", "near_arm_tracking_hands"  # a run's sums: all parts, the hands alone
HANDS = tuple(PARTS.index(name) for name in ("RH", "LH"))
GUARDS = (("near", NEAR_KEY, "near parts"), ("near_hand", HAND_KEY, "near hands"))  # row prefix, run key, label


@dataclass
class TrackCalibration:
    """Sums of squared normalised errors and of axes beyond :data:`BEYOND` σ, per part name (:data:`PARTS`)."""

    node: Node
    scenario: Scenario
    n_parts: int
    arm: ArmModel | None = None  # for the near parts' guard (none: not measured)
    sums: dict[str, np.ndarray] = field(default_factory=lambda: {name: np.zeros(len(FIELDS)) for name in PARTS})
    near: np.ndarray = field(default_factory=lambda: np.zeros((2, len(NEAR_FIELDS))))  # all parts, the hands
    q: np.ndarray | None = None  # the last joint state

    def __post_init__(self) -> None:
        self.node.subscribe("tracker", "main", "sces", "cease/sces/v1", self.on_sces)
        if self.arm is not None:
            self.node.subscribe(
                "arm_driver", "main", "joint_state", "cease/joint_state/v1", self.on_joint_state, QoS.COMMAND
            )

    def on_joint_state(self, msg: Message) -> None:
        self.q = np.asarray(msg.body["q"], float)

    def on_sces(self, msg: Message) -> None:
        """Judge every SCE of a part the scenario has (centre finite) at the message's time."""
        b, t = msg.body, msg.stamp_ns * 1e-9
        x = part_centres(self.scenario, t, self.n_parts)
        ahead, behind = (part_centres(self.scenario, t + s, self.n_parts) for s in (DT, -DT))
        v = (ahead - behind) / (2 * DT)
        for k, pid in enumerate(np.asarray(b["ids"], int)):
            if not 1 <= pid <= self.n_parts or not np.isfinite(x[pid - 1]).all():
                continue
            sd = np.sqrt(np.maximum(np.diagonal(b["cov"][k], axis1=-2, axis2=-1), 1e-12))  # x, o, v, w; σ 0: 1 µm
            z_x = (b["x"][k] - x[pid - 1]) / sd[0]
            z_v = (b["v"][k] - v[pid - 1]) / sd[2]
            row = (3, z_x @ z_x, np.sum(np.abs(z_x) > BEYOND), z_v @ z_v, np.sum(np.abs(z_v) > BEYOND))
            self.sums[PARTS[label_part(pid)[1]]] += row
        if self.arm is not None and self.q is not None:
            self.guard(x, np.asarray(b["x"], float).reshape(-1, 3))

    def guard(self, truth: np.ndarray, tracked: np.ndarray) -> None:
        """Count the parts within :data:`NEAR` of the arm, those with no track within :data:`GUARD`, and the guarded
        ones' distances to their nearest track: over all parts, then the hands."""
        ids = np.flatnonzero(np.isfinite(truth).all(axis=1))
        ids = ids[capsule_clearance(truth[ids], self.arm.capsules_at(self.q)) < NEAR]
        if not len(ids):
            return
        gap = np.linalg.norm(truth[ids][:, None] - tracked[None], axis=-1).min(axis=1, initial=np.inf)
        hand = np.isin(label_part(ids + 1)[1], HANDS)
        for row, mine in enumerate((gap, gap[hand])):
            guarded = mine[mine < GUARD]
            self.near[row] += (len(mine), len(mine) - len(guarded), guarded.sum(), guarded @ guarded)

    def summary(self) -> dict[str, Any]:
        """``track_calibration``: the sums per part name (pooled over runs by :func:`pooled`); with the arm, the near
        parts' guard's sums under :data:`NEAR_KEY` and the hands' under :data:`HAND_KEY` (:func:`pooled_near`)."""
        out = {"track_calibration": {name: [round(float(s), 4) for s in sums] for name, sums in self.sums.items()}}
        if self.arm is None:
            return out
        return out | {
            key: [round(float(s), 6) for s in sums] for key, sums in zip((NEAR_KEY, HAND_KEY), self.near, strict=True)
        }


def pooled(runs: list[dict[str, Any]]) -> dict[str, dict[str, float | int | None]] | None:
    """Per part name and over all parts: the axes judged, the rms of the normalised position and velocity errors and
    the share of axes beyond :data:`BEYOND` σ, over ``runs``; ``None`` if some run was made before it was measured."""
    if not runs or any("track_calibration" not in r for r in runs):
        return None
    per = {name: np.sum([r["track_calibration"][name] for r in runs], axis=0) for name in PARTS}
    per["all"] = np.sum(list(per.values()), axis=0)

    def figures(s: np.ndarray) -> dict[str, float | int | None]:
        n = int(s[0])
        if not n:
            return {"axes": 0, "x_rms": None, "x_beyond_2": None, "v_rms": None, "v_beyond_2": None}
        return {
            "axes": n,
            "x_rms": round(float(np.sqrt(s[1] / n)), 3),
            "x_beyond_2": round(float(s[2] / n), 4),
            "v_rms": round(float(np.sqrt(s[3] / n)), 3),
            "v_beyond_2": round(float(s[4] / n), 4),
        }

    return {name: figures(s) for name, s in per.items()}


def pooled_near(runs: list[dict[str, Any]], key: str = NEAR_KEY) -> dict[str, float | int | None] | None:
    """The parts within :data:`NEAR` of the arm over ``runs`` (``key``: all parts, or :data:`HAND_KEY` the hands):
    how many part-instants, the share with no track within :data:`GUARD`, and the guarded parts' mean and rms distance
    to their nearest track (m); ``None`` if some run was made before it was measured."""
    if not runs or any(key not in r for r in runs):
        return None
    n, unguarded, err, err_sq = np.sum([r[key] for r in runs], axis=0)
    guarded = n - unguarded
    return {
        "parts": int(n),
        "unguarded": round(float(unguarded / n), 4) if n else None,
        "error_m": round(float(err / guarded), 4) if guarded else None,
        "error_rms_m": round(float(np.sqrt(err_sq / guarded)), 4) if guarded else None,
    }


def near_text(policy: str, near: dict[str, Any], hands: dict[str, Any] | None = None) -> str:
    """One line per policy: the near parts' guard (:func:`pooled_near`), and the hands' share when measured."""
    if not near["parts"]:
        return f"{policy:7s} parts within {NEAR:g} m of the arm: none"
    error = "–" if near["error_m"] is None else f"{100 * near['error_m']:.1f} cm (rms {100 * near['error_rms_m']:.1f})"
    line = (
        f"{policy:7s} parts within {NEAR:g} m of the arm: {near['parts']} part-instants, "
        f"{100 * near['unguarded']:.1f} % with no track within {GUARD:g} m; the others' nearest track {error} off"
    )
    if hands is not None:
        unguarded = f"{100 * hands['unguarded']:.1f} % unguarded" if hands["parts"] else "none near"
        line += f"; the hands: {hands['parts']} part-instants, {unguarded}"
    return line


def text(policy: str, calibration: dict[str, dict[str, Any]]) -> str:
    """One line per policy: the rms (and share beyond 2σ) of position and velocity errors in σ, per part."""

    def cell(c: dict[str, Any], what: str) -> str:
        rms, beyond = c[f"{what}_rms"], c[f"{what}_beyond_2"]
        return "–" if rms is None else f"{rms:.2f} ({100 * beyond:.0f} %)"

    parts = ", ".join(f"{name} {cell(c, 'x')} / {cell(c, 'v')}" for name, c in calibration.items())
    return f"{policy:7s} track error / σ, rms (beyond 2σ), position / velocity: {parts}"

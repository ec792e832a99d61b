"""Speed and separation monitoring (ISO/TS 15066 §5.5.4): the protective separation distance and the robot speed it
allows, from the distance between the arm and the nearest SCE envelope.

Eq. (1) of ISO/TS 15066 with a constant-deceleration stop (stopping distance ``v_r T_s / 2``):
``S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z_d + Z_r``.

Two forms: the standard's default (one ``v_h`` = 1.6 m/s for everyone, the fastest link point as ``v_r``), and the
*directed* form the standard allows when the person's speed is monitored: per tracked part, ``v_h`` its speed toward
the arm (tracked, plus ``k_σ`` standard deviations) which may still rise at ``a_h`` up to EN ISO 13855's 2 m/s within
``T_r + T_s``, ``v_r`` the arm's speed toward that part, ``Z_d`` grown by ``k_σ`` position standard deviations, and
``T_s`` the arm's stopping time (the constant-deceleration brake of the driver) plus an onset — in the arm driver,
from the speed the scale allows, the largest scale whose own stop eq. 1 allows (its computation:
:mod:`.ssm_directed`, ``consistent_scale``).

With ``clouds``, the depth points near the arm count too — the measured surface where a track is off, a hand the
detector missed: a point inside a part's grown envelope as that part's surface, moving with it (the measured
position, the tracked speed), any other as an object of unknown kind the standard asks to be kept from at ``v_h``
(:func:`point_owners`, :func:`with_cloud_points`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_positive, check_range
from .geometry import capsule_clearance
from .scene_kernels import nearest_capsule

# SsmParams fields that may be 0 but not below
_NON_NEGATIVE = (
    *("t_r", "t_s", "onset", "restart_delay", "c", "z", "explained", "sigma_floor"),  # times and distances
    *("k_sigma", "own_sigma", "v_unknown"),  # the deviations' weights, the unknown's speed
)


@dataclass(frozen=True)
class SsmParams:
    """ISO/TS 15066 names: ``v_h`` human speed (EN ISO 13855: 1.6 m/s), ``T_r`` reaction time (perception to
    the driver), ``T_s`` stopping time, ``C`` intrusion distance, ``Z_d + Z_r`` position uncertainties."""

    v_h: float = 1.6
    t_r: float = 0.1
    t_s: float = 0.3
    c: float = 0.05
    z: float = 0.05
    rate: float = 0.5  # 1/s: how fast the speed scale may rise again (within the joints' limits; it falls as fast
    # as they allow)
    onset: float = 0.05  # s: from the decision to the brake acting (directed form: T_s = onset + the brake)
    directed: bool = False  # v_h and v_r per tracked part, toward each other (module docstring)
    a_h: float = 5.0  # m/s²: how fast a part may speed up toward the arm (directed form)
    v_max: float = 2.0  # m/s: the fastest a hand moves (EN ISO 13855), where the speed-up ends
    k_sigma: float = 2.0  # standard deviations of the tracked position and speed added to them (directed form)
    clouds: bool = False  # also keep the separation from the cloud points (a part's moving with it, others at v_h)
    explained: float = 0.1  # m: a cloud point this near an SCE envelope (grown by own_sigma k_sigma σ) is that part's
    own_sigma: float = 1.0  # share of an envelope's k_sigma σ_x growth that still makes a cloud point the part's
    v_unknown: float = 1.6  # m/s: how fast a cloud point no part explains is taken to come (the standard's v_h)
    cloud_intrusion: bool = False  # a cloud point's C is the self filter's padding (with_cloud_points' intrusion)
    restart_delay: float = 0.2  # s: an arm SSM held still moves again once motion was allowed this long (restart_held:
    # two clouds of every rig in a row, at 10 Hz)
    sigma_floor: float = 0.0  # m: a tracked position's σ is taken to be at least this (directed form): the model error
    # of its measurements, which fusing many of them does not shrink (campaign.track_truth)

    def __post_init__(self) -> None:
        for name in _NON_NEGATIVE:
            check_range(f"ssm.{name}", getattr(self, name), 0.0, np.inf)
        for name in ("v_h", "a_h", "v_max", "rate"):
            check_positive(f"ssm.{name}", getattr(self, name))
        check_positive("ssm.t_r + t_s", self.t_r + self.t_s)  # eq. 1's divisors
        check_positive("ssm.t_r + onset", self.t_r + self.onset)


def protective_separation(v_r: np.ndarray | float, p: SsmParams) -> np.ndarray:
    """``S_p`` (m) for a robot moving at ``v_r`` (m/s) toward the person (ISO/TS 15066 eq. 1)."""
    return p.v_h * (p.t_r + p.t_s) + np.asarray(v_r) * (p.t_r + 0.5 * p.t_s) + p.c + p.z


def allowed_speed(separation: np.ndarray | float, p: SsmParams) -> np.ndarray:
    """The largest ``v_r`` with ``S_p(v_r) ≤ separation`` (eq. 1 solved for ``v_r``), at least 0."""
    room = np.asarray(separation) - p.v_h * (p.t_r + p.t_s) - p.c - p.z
    return np.maximum(room / (p.t_r + 0.5 * p.t_s), 0.0)


def speed_scale(separation: float, v_r: float, p: SsmParams) -> float:
    """The factor on the planned speed that keeps the separation protective: ``min(1, allowed / v_r)``."""
    if v_r <= 1e-9:
        return 1.0
    return float(min(1.0, allowed_speed(separation, p) / v_r))


def nearest_envelope(x: np.ndarray, radius: np.ndarray, caps: np.ndarray) -> tuple[float, int]:
    """Smallest distance from the arm's capsules ``(C, 7)`` to the SCE envelopes (centres ``x``, ``radius``) and
    which envelope it is (``inf`` and −1 for none)."""
    if len(x) == 0:
        return float("inf"), -1
    gaps = capsule_clearance(np.asarray(x, float), caps[None]) - np.asarray(radius)
    k = int(np.argmin(gaps))
    return float(gaps[k]), k


def separation(x: np.ndarray, radius: np.ndarray, caps: np.ndarray) -> float:
    """Smallest distance from the arm's capsules ``(C, 7)`` to the SCE envelopes (centres ``x``, ``radius``)."""
    return nearest_envelope(x, radius, caps)[0]


def restart_held(
    target: float, k: float, clear_since: float | None, now: float, delay: float
) -> tuple[float, float | None]:
    """SSM's restart after it held the arm still (``k`` = 0; ISO/TS 15066's SSM restarts on its own once the
    protective separation is restored): a ``target`` scale above 0 stays 0 until motion has been allowed for
    ``delay`` s without a break, so a hand that vanishes into the self filter's padding for one cloud, or a track's
    momentary swing, does not let the arm creep under it. Returns the scale and since when motion was allowed
    (``None``: not held)."""
    if target <= 0.0 or k > 0.0:
        return target, None
    since = now if clear_since is None else clear_since
    return (target if now - since >= delay else 0.0), since


def point_owners(points: np.ndarray, seg: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """For each cloud point ``(N, 3)`` the envelope it lies in — segments ``seg`` ``(K, 2, 3)`` grown by ``radius``
    ``(K,)`` —, the nearest when in several, −1 when in none. A part's points move with the part; ISO/TS 15066
    §5.5.4 keeps the protective separation (eq. 1) from a point no part accounts for at the default ``v_h``, its
    speed not being monitored."""
    points = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    if len(seg) == 0 or len(points) == 0:
        return np.full(len(points), -1)
    envelopes = np.concatenate([np.asarray(seg, float).reshape(-1, 6), np.asarray(radius, float)[:, None]], axis=1)
    gap, nearest = nearest_capsule(points, envelopes)  # the envelopes as capsules, compiled
    return np.where(gap <= 0.0, nearest, -1)


@dataclass(frozen=True)
class CloudEnvelopes:
    """The envelopes SSM keeps its distance from, decided once per SCE or cloud update (:func:`with_cloud_points`)
    and taken at any later time with :meth:`at`: the SCEs' and a part's cloud points' (the latter last rows),
    and the unmonitored points."""

    envelopes: tuple[np.ndarray, ...]  # (seg, vel, radius, sigma_x, sigma_v), the owned points' rows to be moved
    owned: np.ndarray  # (M, 3) the owned points as measured
    velocity: np.ndarray  # (M, 3) their parts' velocities
    owned_captured: np.ndarray  # (M,) s: when they were measured
    unmonitored: np.ndarray  # (U, 3)
    unmonitored_captured: np.ndarray  # (U,)
    v_h: float
    intrusion: float = 0.0  # m: every point's sphere starts this large (:func:`with_cloud_points`)

    def at(self, now: float) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, np.ndarray]]:
        """The envelopes with the owned points moved on at their part's speed for their age, and the unmonitored
        spheres (centres, radii ``intrusion + v_h · age``: how far an object at ``v_h`` may have come since): the
        arguments of :func:`~.ssm_directed.directed_inputs`."""
        seg, *rest = self.envelopes
        seg = seg.copy()
        seg[len(seg) - len(self.owned) :] = (self.owned + self.velocity * (now - self.owned_captured)[:, None])[:, None]
        return (seg, *rest), (self.unmonitored, self.intrusion + self.v_h * (now - self.unmonitored_captured))


def with_cloud_points(
    envelopes: tuple[np.ndarray, ...],
    points: np.ndarray,
    captured: np.ndarray,
    owner: np.ndarray,
    v_h: float,
    intrusion: float = 0.0,
) -> CloudEnvelopes:
    """The envelopes ``(seg, vel, radius, sigma_x, sigma_v)`` of :func:`limb_envelopes` with the cloud points of a
    part (``owner`` ≥ 0, from :func:`point_owners`) appended as envelopes of their own — moving at the part's
    velocity, the part's speed deviation, no position deviation (measured) —, and the others apart, unmonitored, to
    be kept from at ``v_h`` (:func:`~.ssm_directed.directed_inputs`); ``captured`` (s) when each point was measured.

    ``intrusion``: each point a sphere of this radius — ISO/TS 15066's intrusion distance ``C`` of a sensor blind
    near the arm: the self filter keeps no point within its padding of a link, so a hand resting on one shows only
    its points beyond the padding, and without it a link sliding along the hand keeps a protective separation to
    them."""
    seg, vel, radius, sigma_x, sigma_v = envelopes
    mine = owner >= 0
    v, zero = vel[owner[mine]].mean(axis=1), np.zeros(int(mine.sum()))
    at_capture = np.repeat(points[mine][:, None], 2, axis=1)
    return CloudEnvelopes(
        (
            np.concatenate([seg, at_capture]),
            np.concatenate([vel, np.repeat(v[:, None], 2, axis=1)]),
            np.concatenate([radius, zero + intrusion]),
            np.concatenate([sigma_x, zero]),
            np.concatenate([sigma_v, sigma_v[owner[mine]]]),
        ),
        points[mine],
        v,
        captured[mine],
        points[~mine],
        captured[~mine],
        v_h,
        intrusion,
    )


def limb_pairs(ids: np.ndarray, links: tuple[tuple[int, int], ...]) -> np.ndarray:
    """The rows ``(L, 2)`` in ``ids`` of the ``links`` (part id pairs) whose parts are both tracked: the limbs
    :func:`limb_envelopes` appends, in its order."""
    row = {int(i): k for k, i in enumerate(ids)}
    return np.array([(row[a], row[b]) for a, b in links if a in row and b in row], int).reshape(-1, 2)


def limb_envelopes(
    ids: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    fields: tuple[np.ndarray, ...],
    links: tuple[tuple[int, int], ...],
    extents: dict[int, tuple[float, float, float]] | None = None,
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]:
    """The SCEs as segments ``(K + L, 2, 3)`` for SSM: each SCE a segment ``x ∓ e`` (``e`` its id's entry of
    ``extents``, else 0: a point), and a segment between the centres of each of ``links`` (part id pairs) both
    tracked — the limb between them. End velocities alike; ``fields`` (per SCE, e.g. radius and standard deviations)
    per segment: a link takes the smaller radius and the larger deviations (``fields[0]`` the radius, the rest
    deviations)."""
    x, v = np.asarray(x, float), np.asarray(v, float)
    pairs = limb_pairs(ids, links)
    half = np.array([(extents or {}).get(int(i), (0.0, 0.0, 0.0)) for i in ids], float).reshape(-1, 3)
    seg = np.concatenate([np.stack([x - half, x + half], axis=1), x[pairs]])
    vel = np.concatenate([np.stack([v, v], axis=1), v[pairs]])
    radius = np.concatenate([fields[0], np.min(fields[0][pairs], axis=1, initial=np.inf)])
    rest = [np.concatenate([f, np.max(f[pairs], axis=1, initial=0.0)]) for f in fields[1:]]
    return seg, vel, (radius, *rest)

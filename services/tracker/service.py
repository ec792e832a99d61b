"""Tracker: fuses every rig's part measurements into SCEs, keeps each rig's safe region, publishes both with
certainty and the CPE against the arm's plan.

Event-driven (issue 16): the SCEs go out as soon as every rig's observations of a frame time are in, or
``coalesce_s`` after the first of them when a rig is late; a ``publish_hz`` heartbeat publishes them when no
observations come (and the safe regions, which evolve on their own timer)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cease_model.arm import ArmModel
from cease_model.orientation import LimbTrack, limb_new, limb_predict, limb_update
from cease_model.safe_region import SafeRegionGrid
from cease_model.tracking import TrackState, beyond_reach, kf_predict, new_track, sce_cpe, track_update, tracks_to_sces
from cease_runtime.bus import Message, Node, QoS

from .association import Relabelling
from .inputs import check_rows, measured_at
from .safe_regions import SafeRegions


@dataclass(frozen=True)
class TrackerParams:
    rigs: tuple[str, ...]
    part_radius: dict[int, float]
    rest_axis: dict[int, np.ndarray] = field(default_factory=dict)  # each part's axis at rest (orientation's zero)
    a_max: float = 5.0
    mirror: tuple[tuple[tuple[int, int], ...], ...] = ()  # per person: left/right pairs, hands first (swaps undone)
    relabel_after: int = 5  # a person's labels exchanged in this many messages in a row: its tracks are (0: never)
    v_max: float = 2.0
    d_max: float = 3.0
    sigma_v0: float = 0.5
    sigma_o: float = 0.2
    sigma_w: float = 0.5
    gate: float = 16.27  # χ²(3) at 99.9 %: a measurement this far (Mahalanobis²) from its track is not it
    manoeuvre_d2: float = 7.81  # a measurement this far (Mahalanobis², χ²(3) 95 %): the part manoeuvres (0: never)
    manoeuvre_a: float = 10.0  # m/s²: ... its track's predictions then grow at a reaching hand's acceleration ...
    manoeuvre_s: float = 0.3  # ... for this long
    regate_after: float = 1.0  # s: a track unmeasured this long takes the next measurement wherever it is (and is
    # tentative again: a false detection must not move a lost track beside the arm)
    drop_after: float = 2.0  # s: a track unmeasured this long is dropped; the safe region covers what is unseen
    reach: dict[int, tuple[int, float]] = field(default_factory=dict)  # part id → (its Body's id, reach m)
    reach_fresh: float = 0.3  # s: a Body track measured this recently (and after the part) bounds the parts' reach
    reseed_after: int = 3  # this many measurements of a part in a row outside its gate: the track is lost, restart
    confirm_after: int = 3  # a part's first track is published once this many measurements agreed ...
    confirm_within: float = 0.5  # ... within this long (s); else it starts over
    alpha_max: float = 20.0  # rad/s²: how fast a limb's angular velocity may change (the ω filter's process noise)
    r_p: float = 0.1
    r_o: float = 0.5
    margin: float = 0.05
    observed_within: float = 0.1
    max_position_var: float = 25.0
    publish_hz: float = 10.0  # heartbeat: SCEs at least this often, and the safe regions
    safe_region_hz: float = 15.0
    coalesce_s: float = 0.010  # how long the other rigs' observations of a frame time are awaited
    max_latency: float = 0.0  # s: fuse measurements at their frame's capture time when at most this old (0: on arrival)


class Tracker:
    def __init__(self, node: Node, params: TrackerParams, arm: ArmModel, grids: dict[str, SafeRegionGrid]) -> None:
        self.node, self.p, self.arm, self.grids = node, params, arm, grids
        self.tracks: dict[int, TrackState] = {}
        self.limbs: dict[int, LimbTrack] = {}  # parts whose limb direction was seen
        self.gated = 0  # measurements outside their track's gate
        self.gated_run: dict[int, int] = {}  # per part: measurements in a row outside the gate
        self.reseeded = 0
        self.dropped = 0  # tracks forgotten after ``drop_after`` unmeasured
        self.detached = 0  # measurements refused and tracks forgotten beyond their Body's reach
        self.tentative: dict[int, tuple[int, float]] = {}  # parts never confirmed: (accepted measurements, since)
        self.candidates: dict[int, tuple[TrackState, int, float]] = {}  # restarts of confirmed tracks, unconfirmed
        self.relabel = Relabelling(params.mirror, params.relabel_after)
        node.details["tracker"] = lambda: {
            **{k: getattr(self, k) for k in ("gated", "reseeded", "dropped", "detached")},
            "relabelled": self.relabel.exchanged,
            "tracks": len(self.tracks),
        }
        self.regions = SafeRegions(grids, params.rigs, params.d_max, params.v_max)
        self.plan: tuple[float, np.ndarray] | None = None  # the arm plan's step and capsules per step
        self.frame_stamp_ns = -1  # the newest frame any fused observation came from (latency tracing)
        self.pending: set[str] = set()  # rigs whose observations came since the SCEs were last published
        self.window = 0  # counts publications: a coalescing timeout of an earlier window does nothing
        self.sces_stamp = -np.inf
        node.subscribe("perception", "*", "observations", "cease/observations/v1", self.on_observations)
        node.subscribe("perception", "*", "visibility", "cease/visibility/v1", self.on_visibility)
        node.subscribe("arm_driver", "main", "arm_plan", "cease/arm_plan/v1", self.on_plan, QoS.COMMAND)
        node.timer(1.0 / params.safe_region_hz, self.evolve_safe_regions)
        node.timer(1.0 / params.publish_hz, self.heartbeat)

    def _rig(self, name: str) -> str:
        if name not in self.grids:
            raise ValueError(f"rig: unknown rig {name!r}")
        return name

    def on_observations(self, msg: Message) -> None:
        self._rig(msg.body["rig"])
        b = msg.body
        check_rows(b)
        t = measured_at(b["frame_stamp_ns"], msg.stamp_ns * 1e-9, self.p.max_latency)
        self.frame_stamp_ns = max(self.frame_stamp_ns, b["frame_stamp_ns"])
        directions = b.get("directions")
        states = (self.tracks, self.limbs, self.tentative, self.candidates, self.gated_run)
        ids = self.relabel(b["ids"].tolist(), b["positions"], b["covariances"], lambda i: self.prior(i, t), states)
        for k, (pid, z, r) in enumerate(zip(ids, b["positions"], b["covariances"], strict=True)):
            if pid not in self.p.part_radius:
                raise ValueError(f"ids: unknown part id {pid}")
            if self.out_of_reach(pid, z, r, t):
                self.detached += 1
                continue
            if directions is not None and np.any(directions[k]):
                self.observe_limb(pid, directions[k], float(b["direction_var"][k]), t)
            self.measure(pid, z, r, t)
        self.coalesce(b["rig"])

    def measure(self, pid: int, z: np.ndarray, r: np.ndarray, t: float) -> None:
        """Fuse one measurement of part ``pid``: start, gate, restart or update its track. A part never confirmed is
        tentative until ``confirm_after`` accepted measurements within ``confirm_within`` (a detector's stray false
        positive must not become a person beside the arm); tentative tracks are not published."""
        track = self.tracks.get(pid)
        count, since = self.tentative.get(pid, (0, t))
        if track is None or (count and t - since > self.p.confirm_within):
            self.restart(pid, z, r, t)
            return
        if t - track.last_seen > self.p.regate_after:  # unmeasured too long: it starts again where it is seen
            self.restart(pid, z, r, t)
            return
        fused = self.fused(track, z, r, t)
        if fused is None:
            self.gated += 1  # a false detection or a left/right swap: the track keeps its prediction ...
            if self.challenge(pid, z, r, t):
                return
            self.gated_run[pid] = self.gated_run.get(pid, 0) + 1
            if self.gated_run[pid] >= self.p.reseed_after:  # ... unless the detector insists: the track is lost
                self.reseeded += 1
                if count:
                    self.restart(pid, z, r, t)
                else:  # confirmed: it stays published until a restart there is confirmed (or it goes stale)
                    self.candidates[pid], self.gated_run[pid] = (new_track(z, r, t, self.p.sigma_v0), 1, t), 0
            return
        self.gated_run[pid] = 0
        self.tracks[pid] = fused
        if count:
            self.tentative[pid] = (count + 1, since)
            if count + 1 >= self.p.confirm_after:
                del self.tentative[pid]

    def reach_bound(self, pid: int, t: float, since: float) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Part ``pid``'s person's Body track at ``t`` (centre, covariance) and the part's reach, when that Body bounds
        it: confirmed, measured within ``reach_fresh`` and after ``since``, the part's own last measurement (a lost
        Body must not push away the parts seen meanwhile)."""
        bound = self.p.reach.get(pid)
        body = None if bound is None else self.tracks.get(bound[0])
        if body is None or bound[0] in self.tentative or not since < body.last_seen >= t - self.p.reach_fresh:
            return None  # no Body, not yet confirmed, unmeasured for reach_fresh, or not since the part
        mean, cov = self.forecast(body, t)
        return mean[:3], cov[:3, :3], bound[1]

    def out_of_reach(self, pid: int, z: np.ndarray, z_cov: np.ndarray, t: float) -> bool:
        """Part ``pid`` measured at ``z`` would be beyond the reach of its person's Body track."""
        mine = self.tracks.get(pid)
        bound = self.reach_bound(pid, t, -np.inf if mine is None else mine.last_seen)
        return bound is not None and beyond_reach(z, z_cov, *bound)

    def forecast(self, track: TrackState, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The track's mean and covariance predicted to ``t`` (the OUE growth since its last update)."""
        return kf_predict(track.mean, track.cov, max(t - track.stamp, 0.0), self.p.a_max)

    def prior(self, pid: int, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Part ``pid``'s confirmed track predicted to ``t`` (``None``: no confirmed track)."""
        track = self.tracks.get(pid)
        return None if track is None or pid in self.tentative else self.forecast(track, t)

    def fused(self, state: TrackState, z: np.ndarray, r: np.ndarray, t: float) -> TrackState | None:
        """``state`` predicted to ``t`` and updated with ``z``, or ``None`` when ``z`` lies outside ``gate``
        (Mahalanobis²) of the prediction (:func:`~cease_model.tracking.track_update`, with the manoeuvre's)."""
        p = self.p
        return track_update(state, z, r, t, p.a_max, p.gate, (p.manoeuvre_d2, p.manoeuvre_a, p.manoeuvre_s))

    def challenge(self, pid: int, z: np.ndarray, r: np.ndarray, t: float) -> bool:
        """A measurement outside a confirmed track's gate may agree with its restart candidate: once
        ``confirm_after`` have within ``confirm_within``, the candidate replaces the track. False detections of a part
        out of view (about 3.7 a second of each label for two rigs) seldom agree, so they no longer seat a phantom."""
        candidate = self.candidates.get(pid)
        if candidate is None:
            return False
        state, count, since = candidate
        state = self.fused(state, z, r, t) if t - since <= self.p.confirm_within else None
        if state is None:
            return False
        if count + 1 >= self.p.confirm_after:
            self.tracks[pid] = state
            del self.candidates[pid]
        else:
            self.candidates[pid] = (state, count + 1, since)
        self.gated_run[pid] = 0
        return True

    def restart(self, pid: int, z: np.ndarray, r: np.ndarray, t: float) -> None:
        """Part ``pid``'s track starts (again) at ``z``, tentative: unpublished until measurements there agree."""
        self.tracks[pid], self.tentative[pid], self.gated_run[pid] = new_track(z, r, t, self.p.sigma_v0), (1, t), 0
        self.candidates.pop(pid, None)

    def coalesce(self, rig: str) -> None:
        """Publish once every rig has reported since the last SCEs, or ``coalesce_s`` after the first one did."""
        self.pending.add(rig)
        if len(self.pending) == len(self.p.rigs):
            self.publish_sces()
        elif len(self.pending) == 1:
            window = self.window
            self.node.after(self.p.coalesce_s, lambda: window == self.window and self.publish_sces())

    def heartbeat(self) -> None:
        self.publish_safe_regions()
        if self.node.now() - self.sces_stamp >= 0.5 / self.p.publish_hz:  # none for 1.5 periods at most
            self.publish_sces()

    def observe_limb(self, pid: int, d: np.ndarray, var: float, t: float) -> None:
        limb = self.limbs.get(pid)
        if limb is None or t - limb.stamp > 1.0:  # unseen for a second: start over
            self.limbs[pid] = limb_new(d, var, t, self.p.sigma_w)
        else:
            self.limbs[pid] = limb_update(limb, d, var, t, self.p.alpha_max)

    def on_visibility(self, msg: Message) -> None:
        self.regions.seen_free(self._rig(msg.body["rig"]), msg.body["cells"], msg.body["free_depth"])

    def evolve_safe_regions(self) -> None:
        self.regions.evolve(self.node.now())

    def on_plan(self, msg: Message) -> None:
        self.plan = (msg.body["dt"], self.arm.capsule_segments(msg.body["q"]))

    def drop_lost(self, now: float) -> None:
        """Forget the tracks unmeasured for ``drop_after`` (their envelopes would have grown over the whole cell,
        stopping the arm under SSM for a part that left; the safe region's potential SCEs stand for the unseen,
        paper §IV-C) and those predicted beyond their Body's reach (coasted away from the person)."""
        for pid, tr in list(self.tracks.items()):
            lost = now - tr.last_seen > self.p.drop_after
            bound = None if lost else self.reach_bound(pid, now, tr.last_seen)  # predicted only when bounded
            if lost or (bound is not None and beyond_reach(self.forecast(tr, now)[0][:3], np.zeros((3, 3)), *bound)):
                for state in (self.tracks, self.tentative, self.candidates, self.gated_run):
                    state.pop(pid, None)
                self.dropped += lost
                self.detached += not lost

    def predicted(self, now: float) -> tuple[list[int], list[TrackState]]:
        """Confirmed tracks predicted to ``now`` (the OUE growth while unobserved), position variance capped."""
        ids, out = sorted(set(self.tracks) - set(self.tentative)), []
        for pid in ids:
            tr = self.tracks[pid]
            mean, cov = self.forecast(tr, now)
            if np.trace(cov[:3, :3]) > 3 * self.p.max_position_var:
                cov *= 3 * self.p.max_position_var / np.trace(cov[:3, :3])
            out.append(TrackState(mean, cov, now, tr.last_seen))
        return ids, out

    def publish_safe_regions(self) -> None:
        for rig, body in self.regions.messages().items():
            self.node.publish(f"safe_region/{rig}", "cease/safe_region/v1", body)

    def publish_sces(self) -> None:
        now = self.node.now()
        self.pending.clear()
        self.window += 1
        self.sces_stamp = now
        self.drop_lost(now)
        ids, tracks = self.predicted(now)
        radius = np.array([self.p.part_radius[i] for i in ids])
        down = np.array([0.0, 0.0, -1.0])
        orient = [
            limb_predict(self.limbs[i], now, self.p.rest_axis.get(i, down)) if i in self.limbs else None for i in ids
        ]
        sces = tracks_to_sces(tracks, radius, self.p.sigma_o, self.p.sigma_w, self.p.r_p, self.p.r_o, orient)
        cpe, total = np.zeros(len(ids)), 0.0
        if self.plan is not None and len(ids):
            dt, caps = self.plan
            observed = np.array([now - tr.last_seen <= self.p.observed_within for tr in tracks])
            cpe, total = sce_cpe(sces, observed, caps, dt, self.p.a_max, self.p.margin)
        self.node.publish(
            "sces",
            "cease/sces/v1",
            {
                "ids": np.array(ids, np.int32),
                "x": sces.x,
                "o": sces.o,
                "v": sces.v,
                "w": sces.w,
                "cov": sces.cov,
                "u": sces.u,
                "radius": sces.radius,
                "cpe": cpe,
                "cpe_total": total,
                "frame_stamp_ns": self.frame_stamp_ns,
            },
        )

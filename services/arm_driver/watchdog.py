"""The arm driver's watchdog: what must be fresh, alive and safe for the arm to move (a protective stop otherwise).

The arm moves only while every watched stream delivered within its ``max_age``, every required service's
liveliness token is present, and the tracker's CPE of the arm's plan has not stayed above ``cpe_threshold`` for
``cpe_grace`` since it rose or since the planner's last new (non-stop) trajectory, whichever is later. After a fault
it resumes only once all of that has held for ``resume_after`` (ISO 10218-1 protective stop: the resume is
deliberate, not a flicker).
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field

HOLDS = ("arm", "inputs", "cpe", "resume", "request")  # what holds the arm (hold_cause), first first


@dataclass(frozen=True)
class Stream:
    """A watched key ``service/instance/topic`` with its schema and the largest age it may reach (s)."""

    service: str
    instance: str
    topic: str
    schema: str
    max_age: float

    @property
    def name(self) -> str:
        return f"{self.service}/{self.instance}/{self.topic}"


@dataclass(frozen=True)
class StreamAges:
    """The largest ages (s) of the watched streams: a 10 Hz stream may miss one period and a half, a 30 Hz one four
    frames (perception drops frames on a busy machine), the 50 Hz head angles five; each below the 200 ms a stop must
    take at most. A service's 100 Hz heartbeat (on Zenoh) six periods: a hang is a stop within 60 ms + one control
    period of the driver, and a handler may take 50 ms; perception with a learned detector (40–65 ms a frame on two
    shared cores) gets 120 ms, and so does the arm planner (its cloud and map handlers and its planning thread share
    one interpreter: beats 61–69 ms old tripped a restarted planner's cell into stop after stop on a loaded machine)."""

    sces: float = 0.18
    vision_trajectory: float = 0.18
    planner_status: float = 0.18
    observations: float = 0.15
    head_angles: float = 0.1
    heartbeat: float = 0.06
    heartbeat_detector: float = 0.12
    heartbeat_planner: float = 0.12


@dataclass(frozen=True)
class WatchdogParams:
    enabled: bool | None = None  # None: on when the cell has an arm planner
    cpe_threshold: float = 0.8
    cpe_grace: float = 0.15
    resume_after: float = 0.5
    ages: StreamAges = field(default_factory=StreamAges)


@dataclass(frozen=True)
class Watched:
    """What the watchdog watches in a cell: streams, and the services (``service/instance``) that must be alive."""

    streams: tuple[Stream, ...]
    required: tuple[str, ...]


class Watchdog:
    def __init__(self, params: WatchdogParams, watched: Watched) -> None:
        self.p, self.watched = params, watched
        self.last = {s.name: float("-inf") for s in watched.streams}
        self.alive = dict.fromkeys(watched.required, False)
        self.cpe = 0.0
        self.cpe_high_since: float | None = None
        self.safe_plan_at = float("-inf")
        self.clear_since: float | None = None

    def seen(self, stream: str, t: float) -> None:
        self.last[stream] = t

    def liveliness(self, name: str, alive: bool) -> None:
        if name in self.alive:
            self.alive[name] = alive

    def cpe_update(self, cpe: float, t: float) -> None:
        self.cpe = cpe
        if cpe <= self.p.cpe_threshold:
            self.cpe_high_since = None
        elif self.cpe_high_since is None:
            self.cpe_high_since = t

    def plan(self, kind: str, t: float) -> None:
        if kind not in ("stop", "brake"):  # a brake alone is no plan yet
            self.safe_plan_at = t

    def faults(self, now: float) -> list[str]:
        """Why the arm may not move now (empty: it may)."""
        out = []
        for s in self.watched.streams:
            age = now - self.last[s.name]
            if age > s.max_age:
                out.append(f"{s.name} {'never received' if age == float('inf') else f'{age * 1e3:.0f} ms old'}")
        out += [f"{name} not alive" for name, ok in self.alive.items() if not ok]
        high = self.cpe_high_since  # a new plan gets its own grace to bring the CPE down, no more
        if high is not None and now - max(high, self.safe_plan_at) >= self.p.cpe_grace:
            out.append(f"CPE {self.cpe:.2f} > {self.p.cpe_threshold} for {self.p.cpe_grace:g} s after the last plan")
        return out

    def may_resume(self, now: float, faults: list[str]) -> bool:
        """True once there have been no faults for ``resume_after``."""
        if faults:
            self.clear_since = None
            return False
        if self.clear_since is None:
            self.clear_since = now
        return now - self.clear_since >= self.p.resume_after


def hold_cause(stopped_by: Collection[str], faults: list[str]) -> str:
    """What holds the arm this step (one of :data:`HOLDS`): the backend's own fault (``arm``), a watched input stale
    or a required service gone (``inputs``; the start's wait for the loop's data too), the CPE gate (``cpe``), the
    watchdog's ``resume_after`` wait with no fault left (``resume``), or a stop another service asked for
    (``request``). ``faults``: :meth:`Watchdog.faults` now."""
    if "arm" in stopped_by:
        return "arm"
    if "watchdog" in stopped_by:
        if any(not f.startswith("CPE ") for f in faults):
            return "inputs"
        return "cpe" if faults else "resume"
    return "request"

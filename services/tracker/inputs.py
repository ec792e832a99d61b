"""What the tracker takes from an observations message beyond the measurements: that its rows agree, and when
they were measured."""

from __future__ import annotations

from typing import Any


def check_rows(b: dict[str, Any]) -> None:
    """Every id has a position and a covariance, and the limb directions (if any) one each with its variance."""
    n = len(b["ids"])
    if not (len(b["positions"]) == len(b["covariances"]) == n):
        raise ValueError(f"positions: {len(b['positions'])} positions, {len(b['covariances'])} covariances for {n} ids")
    directions = b.get("directions")
    if directions is not None and (len(directions) != n or len(b.get("direction_var", ())) != n):
        raise ValueError(f"directions: {len(directions)} directions for {n} ids (and one variance each)")


def measured_at(frame_stamp_ns: int, now: float, max_latency: float) -> float:
    """The measurements' time (s): their frame's capture time when it lies within ``max_latency`` before ``now``
    (the message's time), else ``now`` — fused at their arrival, a detector's delay (42 ms p50 here) would put every
    track a hand's ``v × delay`` behind it (8 cm at 2 m/s). A stamp from no clock (0, −1: benches, old senders) or
    from the future falls back to the message's time. ``max_latency`` 0 (the default, README "Decisions"): on
    arrival."""
    t = frame_stamp_ns * 1e-9
    return t if frame_stamp_ns > 0 and 0.0 <= now - t <= max_latency else now

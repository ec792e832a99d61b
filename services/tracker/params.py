"""The tracker's parameters (defaults; a cell's description sets the rigs, parts and COOS-shared values)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TrackerParams:
    rigs: tuple[str, ...]
    part_radius: dict[int, float]
    rest_axis: dict[int, np.ndarray] = field(default_factory=dict)  # each part's axis at rest (orientation's zero)
    a_max: float = 5.0
    mirror: tuple[tuple[tuple[int, int], ...], ...] = ()  # per person: left/right pairs, hands first (swaps undone)
    v_max: float = 2.0
    d_max: float = 3.0
    sigma_v0: float = 0.5
    sigma_o: float = 0.2
    sigma_w: float = 0.5
    gate: float = 16.27  # χ²(3) at 99.9 %: a measurement this far (Mahalanobis²) from its track is not it
    regate_after: float = 1.0  # s: a track unmeasured this long takes the next measurement wherever it is (and is
    # tentative again: a false detection must not move a lost track beside the arm)
    drop_after: float = 2.0  # s: a track unmeasured this long is dropped; the safe region covers what is unseen
    clear_after: float = 0.3  # s: ... or sooner, once a safe region holds its part's ball free (0: never)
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

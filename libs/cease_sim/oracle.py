"""The ``oracle`` of a campaign: the tracker with perfect knowledge of the people — every part's true centre and
velocity from the scenario, certain (σ ≈ 1 mm), whatever the cameras see. The rest of the loop (safe regions from
the cameras, scheduler, planner, SSM, watchdog) is the cell's. It bounds what better perception could buy: the
contacts it still has are the planner's and the driver's; its productivity is what SSM leaves on these scenes with
people known exactly."""

from __future__ import annotations

import numpy as np

from cease_cell.assembly import Assembly
from cease_model.tracking import TrackState
from cease_runtime.bus import Message, Node
from services.tracker.service import Tracker

from .scenario import Scenario, part_centres

SIGMA = 1e-3  # m, m/s: the oracle's position and velocity standard deviations
DT = 0.01  # s: the central difference of the true centres that is each part's velocity


class OracleTracker(Tracker):
    """:class:`~services.tracker.service.Tracker` whose tracks are the scenario's truth; observations only time
    the SCEs' publication (as they do the tracker's), their contents are ignored."""

    def __init__(self, *args, scenario: Scenario, n_parts: int, **kwargs) -> None:
        self.scenario, self.n_parts = scenario, n_parts
        super().__init__(*args, **kwargs)

    def on_observations(self, msg: Message) -> None:
        self.frame_stamp_ns = max(self.frame_stamp_ns, msg.body["frame_stamp_ns"])
        self.coalesce(self._rig(msg.body["rig"]))

    def predicted(self, now: float) -> tuple[list[int], list[TrackState]]:
        """Every part present at ``now`` (a person's parts exist throughout a scene) with its true state."""
        x = part_centres(self.scenario, now, self.n_parts)
        v = part_centres(self.scenario, now + DT, self.n_parts) - part_centres(self.scenario, now - DT, self.n_parts)
        v /= 2 * DT
        cov = SIGMA**2 * np.eye(6)
        ids = [k + 1 for k in range(self.n_parts) if np.isfinite(x[k]).all()]
        return ids, [TrackState(np.r_[x[i - 1], v[i - 1]], cov.copy(), now, now) for i in ids]


def oracle_tracker(a: Assembly, instance: str, node: Node) -> OracleTracker:
    """The oracle in the tracker's place, with the tracker's parameters (a cell's :class:`Assembly` ``a``)."""
    from cease_cell.builders import tracker_params

    params = tracker_params(a, instance)
    return OracleTracker(node, params, a.arm, a.grids, scenario=a.world, n_parts=len(params.part_radius))

"""The scheduler ages the lookout points by the heads' reported angles and hands the ages to COOS."""

from dataclasses import replace

import numpy as np

from cease_model.bench_scene import SWEEP_CENTRE
from cease_model.coos import Coos
from cease_model.lookout import NEVER, LookoutParams, lookout_points
from cease_model.safe_region import SEEN
from cease_runtime.bus import Message
from services.scheduler.service import Scheduler, SchedulerParams

TABLE = np.array([[-0.4, -1.0, -0.05, 0.8, 1.0, 0.0]])


class FakeNode:
    """What the scheduler uses of a node: subscriptions by topic, a clock set by the test, the published bodies."""

    def __init__(self) -> None:
        self.t, self.handlers, self.sent = 0.0, {}, []

    def subscribe(self, service, instance, topic, schema, handler, qos=None) -> None:
        self.handlers[topic] = handler

    def timer(self, period, callback) -> None:
        pass

    def now(self) -> float:
        return self.t

    def now_ns(self) -> int:
        return round(self.t * 1e9)

    def publish(self, topic, schema, body, qos=None) -> None:
        self.sent.append((topic, body))

    def deliver(self, topic: str, body: dict) -> None:
        self.handlers[topic](Message(topic, "", 0, self.now_ns(), "test", body))


def test_ages_grow_unseen_and_reset_in_view(coos, arm) -> None:
    params = replace(coos.params, lookout=LookoutParams(weight=1.0))
    look = Coos(coos.rigs, coos.grids, params, lookout=lookout_points(params.lookout, TABLE))
    node = FakeNode()
    sched = Scheduler(node, SchedulerParams(rigs=("left", "right")), arm, look)
    assert np.all(sched.lookout_ages == NEVER)
    q = np.tile(SWEEP_CENTRE, (3, 1))
    node.deliver("arm_plan", {"t0_ns": 0, "dt": 0.5, "q": q})
    for r, grid in zip(("left", "right"), look.grids, strict=True):
        n = grid.size
        region = {"rig": r, "depth": np.full(n, 3.0), "reason": np.full(n, SEEN), "source": np.arange(n)}
        node.deliver("safe_region/*", region)
    for r, rig in zip(("left", "right"), look.rigs, strict=True):
        node.deliver("head_angles", {"rig": r, "angles": rig.aim(look.lookout[0])})
    node.t = 1.0
    sched.tick()
    seen = look.lookout_seen(np.stack([sched.angles[r] for r in ("left", "right")]), arm.capsule_segments(q[:1])[0])
    assert seen[0] and not seen.all()
    np.testing.assert_array_equal(sched.lookout_ages, np.where(seen, 0.0, NEVER))
    node.t = 1.25
    sched.tick()
    np.testing.assert_allclose(sched.lookout_ages, np.where(seen, 0.0, NEVER))
    for r, rig in zip(("left", "right"), look.rigs, strict=True):  # both heads turn away from point 0
        node.deliver("head_angles", {"rig": r, "angles": rig.aim(-look.lookout[0])})
    node.t = 1.5
    sched.tick()
    assert sched.lookout_ages[0] == 0.25  # unseen for the 0.25 s since the last plan
    assert {t for t, _ in node.sent} == {"vision_trajectory/left", "vision_trajectory/right"}

"""SSM judged against the truth: the arm violates the protective separation when it moves toward a true part faster
than eq. 1 allows; not when it rests, nor when the part is far."""

import numpy as np
import pytest

from cease_cell.description import CAMPAIGN_SSM
from cease_model.arm import load_jaka_zu7
from cease_model.parts import part_label
from cease_sim.avoidance import people_clearance
from cease_sim.campaign.ssm_truth import SsmTruthMetric

Q = np.array([-0.8, 0.9, -1.5, 0.6, -1.57, 0.0])
HAND = part_label(0, 2)


class _Node:
    def subscribe(self, *args, **kwargs) -> None:
        pass


class _Msg:
    def __init__(self, t: float, q: np.ndarray, qd: np.ndarray) -> None:
        self.stamp_ns, self.body = round(t * 1e9), {"q": q, "qd": qd}


class _Hand:
    """A world of one still hand (a 5 cm ball) at ``at``: the scenario's ``shapes`` for the metric."""

    def __init__(self, at: np.ndarray) -> None:
        self.at = at

    def shapes(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([[*self.at, *self.at, 0.05]]), np.array([HAND])


@pytest.fixture(scope="module")
def arm():
    return load_jaka_zu7()


def _metric(arm, at: np.ndarray) -> SsmTruthMetric:
    accel = np.full(6, 4.0)
    return SsmTruthMetric(_Node(), _Hand(at), arm, CAMPAIGN_SSM, accel, {HAND: 0.05}, (), {})


def _toward(arm, at: np.ndarray) -> np.ndarray:
    """A joint velocity (0.5 rad/s on joint 1) that brings the arm nearer the point ``at``."""
    people = np.array([[*at, *at, 0.05]])
    qd = np.array([0.5, 0, 0, 0, 0, 0])
    nearer = people_clearance(arm.capsule_segments(Q + 0.01 * qd)[0], people)
    return qd if nearer < people_clearance(arm.capsule_segments(Q)[0], people) else -qd


def test_moving_toward_a_near_hand_violates_at_rest_or_far_it_does_not(arm):
    tcp = arm.tcp_positions(Q)[0]
    near = tcp + np.array([0.0, 0.0, 0.18])
    qd = _toward(arm, near)
    m = _metric(arm, near)
    still = np.zeros((HAND, 3))
    scale, part = m.scale(_at(near), still, Q, qd)
    assert scale < 0.5 and part == HAND  # inside eq. 1's separation: the arm should (nearly) stand
    for k, speed in enumerate([qd, qd, np.zeros(6), qd]):  # the first: no velocity known yet, not judged
        m.on_joint_state(_Msg(1.0 + 0.01 * k, Q, speed))
    assert m.violated == [False, True, False, True]  # at rest: no violation, however near
    assert m.summary() == {"ssm_violations": 2, "ssm_violation_s": 0.02}
    assert m.limiting == [0, HAND, 0, HAND]
    assert m.violations() == [(1.01, HAND, 0.01), (1.03, HAND, 0.01)]  # start, limiting part, seconds
    far = tcp + np.array([0.0, 0.0, 1.5])
    assert _metric(arm, far).scale(_at(far), still, Q, _toward(arm, far)) == (1.0, 0)
    coming = still.copy()
    coming[HAND - 1] = [0.0, 0.0, -1.5]  # the hand 0.6 m off, coming down at the arm at 1.5 m/s
    mid = tcp + np.array([0.0, 0.0, 0.6])
    assert m.scale(_at(mid), coming, Q, _toward(arm, mid))[0] < m.scale(_at(mid), still, Q, _toward(arm, mid))[0]


def _at(p: np.ndarray) -> np.ndarray:
    x = np.full((HAND, 3), np.nan)
    x[HAND - 1] = p
    return x


class _Two:
    """Two still parts, a forearm's ends (RA, RH: 5 cm balls), either side of the tool: the limb between them passes
    over it."""

    def __init__(self, a: np.ndarray, b: np.ndarray) -> None:
        self.a, self.b = a, b

    def shapes(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.array([[*self.a, *self.a, 0.05], [*self.b, *self.b, 0.05]]), np.array([HAND - 1, HAND])


def test_a_limb_that_limits_is_reported_by_its_end_nearer_the_arm(arm):
    tcp = arm.tcp_positions(Q)[0]
    a, b = tcp + np.array([-0.35, 0.0, 0.2]), tcp + np.array([0.3, 0.0, 0.2])
    radius = {HAND - 1: 0.05, HAND: 0.05}
    limbed = SsmTruthMetric(_Node(), _Two(a, b), arm, CAMPAIGN_SSM, np.full(6, 4.0), radius, ((HAND - 1, HAND),), {})
    alone = SsmTruthMetric(_Node(), _Two(a, b), arm, CAMPAIGN_SSM, np.full(6, 4.0), radius, (), {})
    x = np.full((HAND, 3), np.nan)
    x[HAND - 2], x[HAND - 1] = a, b
    qd = _toward(arm, tcp + np.array([0.0, 0.0, 0.2]))
    with_limb, part = limbed.scale(x, np.zeros_like(x), Q, qd)
    assert with_limb < alone.scale(x, np.zeros_like(x), Q, qd)[0]  # the forearm over the tool limits, not its ends
    links = arm.capsule_segments(Q)[0]
    ends = [people_clearance(links, np.array([[*p, *p, 0.05]])) for p in (a, b)]
    assert part == (HAND - 1, HAND)[int(np.argmin(ends))]  # the end nearer the arm's links

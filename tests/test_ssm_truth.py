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
    assert m.scale(1.0, Q, qd) < 0.5  # inside eq. 1's separation: the arm should (nearly) stand
    m.on_joint_state(_Msg(1.0, Q, qd))
    m.on_joint_state(_Msg(1.01, Q, np.zeros(6)))  # at rest: no violation, however near
    m.on_joint_state(_Msg(1.02, Q, qd))
    assert m.violated == [True, False, True]
    assert m.summary() == {"ssm_violations": 2, "ssm_violation_s": 0.02}
    far = _metric(arm, tcp + np.array([0.0, 0.0, 1.5]))
    assert far.scale(1.0, Q, _toward(arm, tcp + np.array([0.0, 0.0, 1.5]))) == 1.0

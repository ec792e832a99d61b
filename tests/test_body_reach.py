"""A person's parts stay within reach of their Body: the bound, the table of it, and the tracker refusing a false
detection far from the Body and forgetting a track that coasted away from it."""

import numpy as np
import pytest
from test_services_alone import BODY, Bench, _observation

from cease_cell.loading import _parts
from cease_model.parts import DEFAULT_PARTS, Part, body_reach, part_label
from cease_model.tracking import beyond_reach
from cease_sim.cell import Cell
from cease_sim.scenario import load_scenario

HAND = part_label(0, 2)  # RH


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(load_scenario("exp1"), error_model=False)  # the perfect detector: exact measurements


def test_beyond_reach_needs_three_deviations_past_the_reach():
    body, tight, loose = np.zeros(3), np.eye(3) * 0.01**2, np.eye(3) * 0.2**2
    assert not beyond_reach(np.array([0.9, 0, 0]), tight, body, tight, 1.0)
    assert beyond_reach(np.array([1.1, 0, 0]), tight, body, tight, 1.0)  # 0.1 m past, σ of the distance 1.4 cm
    assert not beyond_reach(np.array([1.1, 0, 0]), loose, body, tight, 1.0)  # a vague measurement may be the hand
    assert not beyond_reach(np.array([0, 0, 1.5]), np.diag([0, 0, 0.2**2]), body, tight, 1.0)  # 0.5 < 3 × 0.2


def test_body_reach_maps_every_persons_parts_to_their_body():
    table = body_reach(DEFAULT_PARTS, 2)
    assert table[part_label(1, 2)] == (part_label(1, 0), 1.0) and table[part_label(0, 1)] == (BODY, 0.7)
    assert BODY not in table and len(table) == 8
    assert body_reach((Part("RH", 0.05, 0.03, reach=1.0),), 1) == {}  # no Body: no bound
    assert _parts({"parts": [{"name": "RH", "radius": 0.05}]})[0].reach == 1.0  # a cell file keeps the default
    with pytest.raises(ValueError, match="parts.0.reach"):
        _parts({"parts": [{"name": "RH", "radius": 0.05, "reach": -1.0}]})


def _feed(b: Bench, at: float, pid: int, x) -> None:
    b.feed(at, "perception", "left", "observations", "cease/observations/v1", _observation("left", pid, x, 1e-4))


def test_the_tracker_refuses_a_part_beyond_its_bodys_reach_and_forgets_one_that_coasted_away(cell):
    b = Bench(cell, "tracker", "main")
    body, hand = np.array([1.5, 0.0, 1.1]), np.array([1.0, 0.0, 1.0])
    for k in range(5):  # body and hand seen together
        _feed(b, 0.02 + 0.033 * k, BODY, body)
        _feed(b, 0.021 + 0.033 * k, HAND, hand + np.array([0.0, 0.05 * k, 0.0]))  # the hand moving at 1.5 m/s
    for k in range(5, 40):  # then the body alone: the hand's track coasts on at 1.5 m/s
        _feed(b, 0.02 + 0.033 * k, BODY, body)
    _feed(
        b, 0.5, HAND, body + np.array([0.0, 0.0, 1.6])
    )  # a false detection 1.6 m above the body, while its track is stale
    b.bus.run_until(0.52)
    tracker = b.service
    assert tracker.detached == 1 and tracker.tracks[HAND].last_seen < 0.2  # refused: the stale track kept
    b.bus.run_until(1.4)
    assert HAND not in tracker.tracks and tracker.detached == 2 and tracker.dropped == 0  # coasted away: forgotten
    for k in range(3):  # the hand seen again beside the body: a new track
        _feed(b, 1.4 + 0.033 * k, HAND, hand)
    b.bus.run_until(1.5)
    assert HAND in tracker.tracks and tracker.detached == 2


def test_a_body_unmeasured_for_reach_fresh_bounds_nothing(cell):
    b = Bench(cell, "tracker", "main")
    for k in range(4):
        _feed(b, 0.02 + 0.033 * k, BODY, np.array([1.5, 0.0, 1.1]))
    far = np.array([0.2, 1.0, 1.0])  # 1.8 m from where the Body track is: the person moved on, unseen
    for k in range(4):
        _feed(b, 0.5 + 0.033 * k, HAND, far)  # the Body last measured 0.38 s before (reach_fresh 0.3 s)
    b.bus.run_until(0.65)
    assert b.service.detached == 0 and HAND in b.service.tracks

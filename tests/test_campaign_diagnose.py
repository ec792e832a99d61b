"""The campaign diagnosis: each moving contact classified by what the cameras, the detector and the tracker did."""

from types import SimpleNamespace

import numpy as np
import pytest

from cease_model.arm import load_jaka_zu7
from cease_model.cell import default_coos
from cease_model.parts import PARTS, part_label, rest_label
from cease_sim.campaign.diagnose import TraceMetric, touching_part
from cease_sim.campaign.scenes import draw_scene
from cease_sim.scenario import build_scenario, part_centres


class _Node:
    def subscribe(self, *args, **kwargs) -> None:
        pass


@pytest.fixture(scope="module")
def scenario():
    table, _ = draw_scene(0, 6.0)
    return build_scenario(table, "test")


def _trace(
    scenario, in_view: bool, seen: bool, detected: bool, error: float, mirror: float | None = None
) -> TraceMetric:
    coos = default_coos()
    trace = TraceMetric(_Node(), scenario, coos.rigs, ("left", "right"), 5 * len(scenario.people))
    n = trace.n_parts
    for t in np.arange(1.0, 2.01, 1 / 30):
        trace.frames.append((t, np.full(n, in_view), np.full(n, seen)))
        if detected:
            trace.detected[round(t * 1e9)] = {3}
    truth = part_centres(scenario, 2.0, n)[2]
    tracks = {3: (truth + np.array([error, 0.0, 0.0]), 0.9)}
    if mirror is not None:  # the left hand's track (id 5), ``mirror`` m from the right hand
        tracks[5] = (truth + np.array([0.0, mirror, 0.0]), 0.9)
    trace.tracks.append((1.95, tracks))
    trace.events.append((1.8, "replan"))
    return trace


@pytest.mark.parametrize(
    "case, why",
    [
        ((False, False, False, 0.0), "out_of_view"),
        ((True, False, False, 0.0), "occluded"),
        ((True, True, False, 0.0), "detector"),
        ((True, True, True, 0.5), "tracker"),
        ((True, True, True, 0.02), "reaction"),
    ],
)
def test_contacts_are_classified_by_the_first_link_that_failed(scenario, case, why):
    got = _trace(scenario, *case).explain(2.0, 3, 1.0, 0.15)
    assert got["why"] == why and got["part"] == 3
    assert got["planner"] == (["replan@-0.20"])


def test_a_hand_tracked_under_its_mirror_label_was_guarded(scenario):
    """Identities swapped (the right hand's track on the left hand, the left hand's on the right): the planner and
    SSM kept away from an SCE on the hand, so the contact is the reaction's, not the tracker's."""
    swapped = _trace(scenario, True, True, True, 0.4, mirror=0.05).explain(2.0, 3, 1.0, 0.15)
    assert swapped["why"] == "reaction" and swapped["nearest_track"] == 5 and swapped["track_error_m"] == 0.4
    assert swapped["nearest_track_m"] == 0.05
    far = _trace(scenario, True, True, True, 0.4, mirror=0.3).explain(2.0, 3, 1.0, 0.15)
    assert far["why"] == "tracker" and far["nearest_track"] == 5


def test_the_touching_part_is_the_nearest_to_the_links(scenario):
    arm = load_jaka_zu7()
    q = np.array([0.0, 1.3, -1.6, 0.3, -1.57, 0.0])
    _, labels = scenario.shapes(3.0)
    part = touching_part(scenario, arm, 3.0, q)
    assert part in set(labels.tolist()) and 1 <= part <= len(PARTS)
    tcp = arm.tcp_positions(q[None])[0]
    shin = np.r_[tcp, tcp - [0.0, 0.0, 0.3], 0.08]  # the second person's leg against the tool, a hand far off
    hand = np.r_[tcp + 2.0, tcp + 2.0, 0.05]
    legs = SimpleNamespace(shapes=lambda t: (np.array([shin, hand]), np.array([rest_label(1), part_label(1, 2)])))
    assert touching_part(legs, arm, 3.0, q) == part_label(1, 0)  # a leg counts as its person's Body


def test_a_part_with_no_track_has_no_track_error(scenario):
    trace = _trace(scenario, True, True, True, 0.0)
    trace.tracks.clear()
    got = trace.explain(2.0, 3, 1.0, 0.15)
    assert got["why"] == "tracker" and got["track_error_m"] is None and got["nearest_track_m"] is None  # JSON: null

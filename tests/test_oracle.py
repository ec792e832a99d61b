"""The campaign's oracle: the tracker replaced by the scenario's truth, the rest of the loop unchanged."""

import numpy as np

from cease_sim.cell import Cell
from cease_sim.coverage import run_lockstep
from cease_sim.human import PARTS
from cease_sim.scenario import load_scenario, part_centres


def test_the_oracle_publishes_every_part_where_it_truly_is_on_the_cameras_clock():
    scenario = load_scenario("exp1")
    cell = Cell(scenario, policy="cease", oracle=True)
    seen: list = []

    class Watch:
        def __init__(self, node):
            node.subscribe("tracker", "main", "sces", "cease/sces/v1", seen.append)

    run_lockstep(cell, 0.5, {"watch": Watch})
    n = len(scenario.people) * len(PARTS)
    late = [m for m in seen if m.stamp_ns > 0.2e9]
    assert len(late) >= 8  # each camera frame (30 Hz), as the tracker: the observations time them
    for m in late:
        t = m.stamp_ns * 1e-9
        assert m.body["ids"].tolist() == list(range(1, n + 1))
        np.testing.assert_allclose(m.body["x"], part_centres(scenario, t, n), atol=1e-9)
        expected_v = (part_centres(scenario, t + 0.01, n) - part_centres(scenario, t - 0.01, n)) / 0.02
        np.testing.assert_allclose(m.body["v"], expected_v, atol=1e-9)
        assert np.all(m.body["u"] > 0.85)  # position certain; the orientation unknown (the tracker's σ_o)
        assert np.all(np.sqrt(m.body["cov"][:, 0].diagonal(axis1=-2, axis2=-1)) <= 2e-3)

"""The hindsight coverage bound: which aims see which parts, the joint search over the rigs' aims, the servo limit."""

import itertools
import json

import numpy as np
import pytest

from cease_model.raycast import noisy_frame, render_depth
from cease_sim.campaign import coverage_bound as cb
from cease_sim.campaign.scenes import write_scene
from cease_sim.cell import Cell
from cease_sim.human import PARTS
from cease_sim.scenario import load_scenario
from services.sim_world.rigs import sim_rigs
from services.sim_world.service import scene_shapes

COARSE = cb.BoundParams(every=0.5, pan_step_deg=30.0, tilt_step_deg=30.0)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    drawn = write_scene(tmp_path_factory.mktemp("bound"), 1, 2.0)  # side_reach: a person beside a rig
    scenario = load_scenario(drawn["file"])
    cell = Cell(scenario, "cease", 1)
    return drawn, scenario, cell, sim_rigs(cell.description)


def _shapes(scenario, cell, t):
    """The scene at ``t`` (the arm on its task) and its people's capsules, as the bound sees them."""
    return scene_shapes(scenario, t, cell.arm, scenario.arm(t)[0], cell.description.boxes), scenario.shapes(t)[0]


def test_a_part_counts_as_seen_as_the_sim_worlds_ground_truth_counts_it(scene):
    _, scenario, cell, rigs = scene
    n = len(scenario.people) * len(PARTS)
    for t, rig in itertools.product((0.3, 1.7), rigs):
        shapes, people = _shapes(scenario, cell, t)
        rot, centre = rig.geometry.camera_pose(rig.initial)
        depth, labels = render_depth(rig.camera, rot, centre, *shapes, rig.geometry.far)
        counts = np.zeros(n, np.int32)
        noisy_frame(
            depth,
            labels,
            np.zeros((0, 0), np.float32),
            *rig.camera.depth_noise_factors(),
            rig.geometry.near,
            counts,
            len(PARTS),
        )
        seen = cb.seen_parts(rig, rig.initial[None], shapes, people, n, cell.min_pixels)[0]
        np.testing.assert_array_equal(seen, counts >= cell.min_pixels)


def test_the_view_pre_test_skips_only_aims_that_see_no_part(scene, monkeypatch):
    _, scenario, cell, rigs = scene
    n = len(scenario.people) * len(PARTS)
    shapes, people = _shapes(scenario, cell, 1.0)
    for rig in rigs:
        grid = cb.aim_grid(rig, COARSE)
        assert grid.shape == (int(np.prod(cb.grid_shape(rig, COARSE))), 2)
        skipped = ~cb.could_see(rig, grid, people)
        assert 0 < skipped.sum() < len(grid)
        tested = cb.seen_parts(rig, grid, shapes, people, n, cell.min_pixels)
        with monkeypatch.context() as m:
            m.setattr(cb, "could_see", lambda r, s, p: np.ones(len(s), bool))
            every = cb.seen_parts(rig, grid, shapes, people, n, cell.min_pixels)
        np.testing.assert_array_equal(tested, every)
        assert every.any()


def _paths(shape, frames, reach):
    """Every aim trajectory over a one-rig grid moving at most ``reach`` steps per axis per frame (brute force)."""
    cells = list(itertools.product(range(shape[0]), range(shape[1])))
    for path in itertools.product(cells, repeat=frames):
        if all(max(abs(a[0] - b[0]), abs(a[1] - b[1])) <= reach for a, b in itertools.pairwise(path)):
            yield [a[0] * shape[1] + a[1] for a in path]


def test_the_servo_aims_are_the_best_trajectory_within_the_servo_speed():
    rng = np.random.default_rng(5)
    shape, frames = (3, 2), 4
    scores = [rng.integers(0, 6, shape[0] * shape[1]) for _ in range(frames)]
    best = max(sum(int(s[g]) for s, g in zip(scores, path, strict=True)) for path in _paths(shape, frames, 1))
    seen = cb.hindsight_aims(scores, [shape], [(1, 1)])
    assert seen["servo"] == best
    assert seen["fixed"] <= seen["servo"] <= seen["free"]
    assert cb.hindsight_aims(scores, [shape], [(0, 0)])["servo"] == seen["fixed"]
    assert cb.hindsight_aims(scores, [shape], [(2, 2)])["servo"] == seen["free"]


def test_two_rigs_are_searched_jointly_for_the_most_parts_together():
    a = np.array([[1, 1, 0, 0], [0, 0, 1, 0]], bool)
    b = np.array([[1, 1, 0, 0], [0, 0, 0, 1], [0, 0, 1, 1]], bool)
    score = cb.joint_score([a, b])
    assert score.shape == (2, 3) and score.max() == 4 and score[0, 2] == 4 and score[0, 0] == 2
    with pytest.raises(ValueError, match="one or two rigs"):
        cb.joint_score([a, a, a])


def test_bad_bound_parameters_are_named():
    with pytest.raises(ValueError, match="pan_step_deg"):
        cb.BoundParams(pan_step_deg=0.0)
    with pytest.raises(ValueError, match="every"):
        cb.BoundParams(every=-1.0)


def test_a_campaigns_bound_per_family(scene, tmp_path):
    drawn, *_ = scene
    (tmp_path / "campaign.json").write_text(
        json.dumps(
            {"scene_list": [drawn], "duration_s": 1.0, "families": {drawn["family"]: {"static": {"coverage_avg": 0.2}}}}
        )
    )
    result = cb.campaign_bound(tmp_path, COARSE, 1)
    fam = result["families"][drawn["family"]]
    assert fam["scenes"] == 1 and 0.0 < fam["fixed"] <= fam["servo"] <= fam["free"] <= 1.0
    assert json.loads((tmp_path / "coverage_bound.json").read_text())["families"] == result["families"]
    row = next(r for r in cb.bound_table(result).splitlines() if r.startswith(f"| {drawn['family']} "))
    assert row.endswith(f"| {fam['servo'] - 0.2:+.3f} |")
    with pytest.raises(ValueError, match="campaign.json"):
        cb.campaign_bound(tmp_path / "nowhere", COARSE, 1)

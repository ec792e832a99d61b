"""`cease experiment sweep --campaign-seed`: training scenes only, settings ranked by the issue's targets."""

import pytest

from cease_cli.main import main
from cease_sim.campaign.runner import cell_overrides
from cease_sim.campaign.sweep import rank_key, score, setting_rows, sweep_line, training_scenes


def _run(seed: int, moving: int, segments: int, cov: float, near: int = 0) -> dict:
    return {
        "seed": seed,
        "contacts_moving": moving,
        "near_misses_moving": moving + near,
        "near_moving_s": 0.05 * (moving + near),
        "min_separation_m": 0.1 - moving,
        "segments": segments,
        "coverage": {"Avg": cov},
        "ssm_violations": near,
        "ssm_violation_s": 0.1 * near,
        "rest_s": 1.0,
    }


def test_tuning_refuses_evaluation_scenes():
    assert training_scenes(0, 10) == range(10)
    for seed, n in ((10000, 5), (9998, 5), (0, 0)):
        with pytest.raises(ValueError, match="training|evaluation"):
            training_scenes(seed, n)


def test_the_cli_refuses_evaluation_scenes_before_running_anything(tmp_path, capsys):
    assert main(["experiment", "sweep", "--campaign-seed", "10000", "--n", "3", "--out", str(tmp_path)]) == 2
    assert "training scenes only" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_score_and_ranking_follow_the_targets():
    refs = {0: 10, 1: 10}
    safe_slow = score([_run(0, 0, 5, 0.9), _run(1, 0, 5, 0.9)], refs)
    safe = score([_run(0, 0, 9, 0.6), _run(1, 0, 9, 0.7)], refs)
    better = score([_run(0, 0, 9, 0.8), _run(1, 0, 9, 0.7)], refs)
    touching = score([_run(0, 1, 10, 0.95), _run(1, 0, 10, 0.95)], refs)
    assert safe["productivity"] == 0.9 and safe["families"] == {"front_reach": 0.6, "side_reach": 0.7}
    assert touching["contacts_moving"] == 1 and touching["touched"] == 1
    close = score([_run(0, 0, 9, 0.8, near=2), _run(1, 0, 9, 0.7)], refs)
    assert close["near_misses_moving"] == 2 and close["near_moving_s"] == 0.1
    ranked = sorted([touching, safe_slow, safe, better], key=rank_key)
    assert ranked == [better, safe, safe_slow, touching]


def test_each_setting_is_paired_against_the_first_on_the_same_scenes():
    scenes = [{"seed": s, "family": "front_reach", "task": "sweep"} for s in range(6)]
    refs = [{"seed": s, "policy": "reference", "segments": 10, "rest_s": 0.5} for s in range(6)]
    shipped = [_run(s, 0, 5, 0.6, near=1) for s in range(6)]
    faster = [_run(s, int(s == 0), 6, 0.6) for s in range(6)]  # a segment more everywhere, one scene touched
    rows = setting_rows(scenes, refs + shipped + faster, [{"x": 0.0}, {"x": 1.0}])
    first, second = sorted(rows, key=lambda r: r["params"]["x"])
    assert "paired_vs_first" not in first and first["ssm_violations"] == 6
    c = second["paired_vs_first"]
    assert c["productivity"]["diff"] == 0.1 and c["productivity"]["ci95"] == [0.1, 0.1]
    assert c["scenes_touched_alone"] == [1, 0] and c["ssm_violations"] == [0, 6]
    assert c["coverage_avg"]["diff"] == 0.0
    line = sweep_line(second)
    assert "against the first setting: productivity +0.100 [+0.100, +0.100]" in line and "SSM violations 0" in line
    assert "near_unguarded" not in second and "near parts" not in line  # runs from before the guard was measured
    for k, r in enumerate(shipped + faster):  # the guard: 2 of 10 near part-instants unguarded, then 1 of 10
        r["near_arm_tracking"] = [10.0, 2.0 if k < 6 else 1.0, 0.4, 0.02]
        r["near_arm_tracking_hands"] = [4.0, 1.0 if k < 6 else 0.0, 0.1, 0.01]  # the hands: 1 of 4, then none
    first, second = sorted(
        setting_rows(scenes, refs + shipped + faster, [{"x": 0.0}, {"x": 1.0}]), key=lambda r: r["params"]["x"]
    )
    assert second["near_unguarded"] == 0.1 and second["paired_vs_first"]["near_unguarded"] == [0.1, 0.2]
    assert sweep_line(first).endswith("near parts unguarded 20.0 %, near hands unguarded 25.0 %")
    line = sweep_line(second)
    assert "near parts unguarded 10.0 %, near hands unguarded 0.0 %\n" in line
    assert "coverage +0.000 [+0.000, +0.000]; near parts unguarded -10.0" in line
    assert "; near hands unguarded -25.0 [-25.0, -25.0] points;" in line


def test_overrides_reach_the_coos_parameters_and_the_cell():
    from cease_cell.description import CAMPAIGN_SSM, DEFAULT_COOS

    got = cell_overrides({"a_max": 3.0, "min_pixels": 25.0})
    assert got["coos_params"].a_max == 3.0 and got["coos_params"].r_p == DEFAULT_COOS.r_p
    assert got["min_pixels"] == 25 and isinstance(got["min_pixels"], int)
    assert cell_overrides({}) == {"ssm": CAMPAIGN_SSM}
    ssm = cell_overrides({"ssm.a_h": 3.0})["ssm"]
    assert ssm.a_h == 3.0 and ssm.directed and ssm.k_sigma == CAMPAIGN_SSM.k_sigma
    assert cell_overrides({"ssm.off": 1.0})["ssm"] is None
    with pytest.raises(ValueError, match="unknown parameter 'nope'"):
        cell_overrides({"nope": 1.0})
    with pytest.raises(ValueError, match="unknown parameter 'ssm.nope'"):
        cell_overrides({"ssm.nope": 1.0})
    assert cell_overrides({"tracker.drop_after": 4.0})["tracker"] == {"drop_after": 4.0}
    whole = cell_overrides({"tracker.relabel_after": 0.0})["tracker"]["relabel_after"]  # an int field: an int
    assert whole == 0 and isinstance(whole, int)
    with pytest.raises(ValueError, match="tracker.reseed_after: a whole number, got 2.5"):
        cell_overrides({"tracker.reseed_after": 2.5})
    with pytest.raises(ValueError, match="unknown parameter 'tracker.nope'"):
        cell_overrides({"tracker.nope": 1.0})
    fewer = cell_overrides({"potentials.max_count": 8.0})["coos_params"]
    assert fewer.potentials.max_count == 8 and isinstance(fewer.potentials.max_count, int)
    assert fewer.a_max == DEFAULT_COOS.a_max
    with pytest.raises(ValueError, match="unknown parameter 'nope.x'"):
        cell_overrides({"nope.x": 1.0})


def test_a_tracker_override_reaches_the_tracker():
    from cease_cell.builders import tracker_params
    from cease_sim.cell import Cell
    from cease_sim.scenario import load_scenario

    cell = Cell(load_scenario("exp1"), tracker={"drop_after": 4.0})
    assert tracker_params(cell.assembly, "main").drop_after == 4.0
    assert tracker_params(Cell(load_scenario("exp1")).assembly, "main").drop_after == 2.0


def test_a_planner_override_reaches_the_arm_planner():
    from cease_cell.builders import arm_planner_params
    from cease_sim.cell import Cell
    from cease_sim.scenario import load_scenario

    planning = cell_overrides({"planner.sce_padding": 0.2})["planning"]
    cell = Cell(load_scenario("handover"), planner=True, planning=planning)
    assert arm_planner_params(cell.assembly, "main").planner.sce_padding == 0.2
    with pytest.raises(ValueError, match="unknown parameter 'planner.nope'"):
        cell_overrides({"planner.nope": 1.0})


def test_a_watchdog_override_reaches_the_arm_driver():
    from cease_cell.builders import arm_driver_params
    from cease_sim.cell import Cell
    from cease_sim.scenario import load_scenario

    guard = cell_overrides({"watchdog.cpe_threshold": 1.0, "watchdog.resume_after": 0.25})["guard"]
    cell = Cell(load_scenario("handover"), planner=True, guard=guard)
    watchdog = arm_driver_params(cell.assembly, "main").watchdog
    assert (watchdog.cpe_threshold, watchdog.resume_after, watchdog.cpe_grace) == (1.0, 0.25, 0.15)
    with pytest.raises(ValueError, match="unknown parameter 'watchdog.enabled'"):
        cell_overrides({"watchdog.enabled": 0.0})  # the cell's watchdog field says that
    with pytest.raises(ValueError, match="unknown parameter 'guard'"):
        cell_overrides({"guard": 1.0})  # a table, set by its fields

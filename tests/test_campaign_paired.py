"""CEASE against each baseline on the same scenes: the paired differences, the sign test, pooling campaigns."""

import argparse
import csv
import json

import pytest

from cease_cli import campaign as campaign_cli
from cease_sim.campaign.paired import comparisons, paired, pooled, sign_test, text

FIELDS = ("seed", "family", "policy", "contacts_moving", "segments", "reference_segments", "coverage_avg")


def _table():
    """Six scenes, two families: CEASE touches scene 1 alone, fixed scenes 2, 3 (twice) and 4 alone."""
    rows = []
    for seed in range(6):
        family = "link_hold" if seed < 3 else "crowd"
        rows.append(dict(zip(FIELDS, (seed, family, "cease", int(seed == 1), 4, 5, 0.7), strict=True)))
        contacts = {2: 1, 3: 2, 4: 1}.get(seed, 0)
        rows.append(dict(zip(FIELDS, (seed, family, "fixed", contacts, 3, 5, 0.6 if seed < 3 else 0.5), strict=True)))
    return rows


def test_sign_test_is_mcnemars_exact_two_sided_p():
    assert sign_test(0, 0) == 1.0
    assert sign_test(0, 5) == pytest.approx(2 / 32)
    assert sign_test(6, 0) == pytest.approx(2 / 64)
    assert sign_test(3, 3) == 1.0


def test_paired_differences_of_contacts_productivity_and_coverage():
    c = paired(_table(), "cease", "fixed")
    assert c["scenes"] == 6 and c["contacts_moving"] == [1, 4] and c["scenes_touched_alone"] == [1, 3]
    assert c["sign_test_p"] == pytest.approx(0.625)
    gap = c["contacts_moving_per_scene"]
    assert gap["diff"] == pytest.approx(-0.5) and gap["ci95"][0] <= -0.5 <= gap["ci95"][1]
    assert c["productivity"]["diff"] == pytest.approx((24 - 18) / 30)
    assert c["coverage_avg"]["diff"] == pytest.approx(0.15)
    fam = c["coverage_avg_by_family"]
    assert fam["link_hold"]["diff"] == pytest.approx(0.1) and fam["crowd"]["diff"] == pytest.approx(0.2)
    assert fam["link_hold"]["ci95"] == pytest.approx([0.1, 0.1]) and fam["crowd"]["scenes"] == 3
    assert "worst family link_hold +0.100" in text({"fixed": c})


def test_near_misses_are_paired_when_every_row_measured_them():
    table = _table()
    assert "near_misses_moving" not in paired(table, "cease", "fixed")
    for r in table:
        cease = r["policy"] == "cease"
        r["near_misses_moving"] = (2 if r["seed"] == 0 else 0) if cease else int(r["seed"] in (2, 3, 4, 5))
        r["near_moving_s"] = 0.1 * r["near_misses_moving"]
    c = paired(table, "cease", "fixed")
    assert c["near_misses_moving"] == [2, 4] and c["near_misses_moving_scenes_alone"] == [1, 4]
    assert c["near_misses_moving_sign_test_p"] == pytest.approx(sign_test(1, 4))
    assert c["near_moving_s_per_scene"]["diff"] == pytest.approx((0.2 - 0.4) / 6, abs=1e-4)
    assert "near misses (< 5 cm) moving 2 vs 4" in text({"fixed": c})
    table[0]["near_moving_s"] = ""  # a row read from an older runs.csv
    assert "near_misses_moving" not in paired(table, "cease", "fixed")


def test_near_parts_unguarded_are_pooled_per_policy_and_paired_by_scene():
    table = _table()
    assert "near_unguarded" not in paired(table, "cease", "fixed")
    for r in table:  # CEASE: 1 of 10 part-instants unguarded per scene; fixed: 3 of 10 on scene 0, 0 of 30 elsewhere
        cease, first = r["policy"] == "cease", r["seed"] == 0
        parts, unguarded = (10, 1) if cease else ((10, 3) if first else (30, 0))
        r["near_parts"], r["near_unguarded"] = str(parts), str(unguarded)  # as runs.csv gives them
    c = paired(table, "cease", "fixed")
    assert c["near_unguarded"] == [pytest.approx(6 / 60), pytest.approx(3 / 160, abs=1e-4)]
    gap = c["near_unguarded_gap"]  # shares of the pooled instants, not a mean of per-scene shares (+0.05)
    assert gap["diff"] == pytest.approx(6 / 60 - 3 / 160, abs=1e-4) and gap["ci95"][0] < gap["diff"] < gap["ci95"][1]
    assert "near parts unguarded 10.0 % vs 1.9 %, +8.1 [" in text({"fixed": c})
    assert "near_hand_unguarded" not in c  # the hands' columns absent (a campaign from before they were split)
    for r in table:  # the hands: CEASE 1 of 4 unguarded on every scene, fixed none of 4
        r["near_hand_parts"], r["near_hand_unguarded"] = "4", "1" if r["policy"] == "cease" else "0"
    c = paired(table, "cease", "fixed")
    assert c["near_hand_unguarded"] == [0.25, 0.0] and c["near_hand_unguarded_gap"]["ci95"] == pytest.approx([0.25] * 2)
    assert "near hands unguarded 25.0 % vs 0.0 %, +25.0 [+25.0, +25.0] points" in text({"fixed": c})
    for r in table:  # fixed leaves one more of 10 unguarded than CEASE on every scene, whatever CEASE's count
        r["near_parts"] = 10
        r["near_unguarded"] = r["seed"] % 3 + (r["policy"] == "fixed")
    gap = paired(table, "cease", "fixed")["near_unguarded_gap"]  # resampled together: the difference never varies
    assert gap["diff"] == pytest.approx(-0.1) and gap["ci95"] == pytest.approx([-0.1, -0.1])
    kept = table[1]["near_parts"]
    table[1]["near_parts"] = ""  # a row read from an older runs.csv
    assert "near_unguarded" not in paired(table, "cease", "fixed")
    table[1]["near_parts"] = kept
    for r in (r for r in table if r["policy"] == "fixed"):  # a policy with no part near the arm: no share
        r["near_parts"] = r["near_unguarded"] = 0
    assert "near_unguarded" not in paired(table, "cease", "fixed")


def test_comparisons_pair_only_scenes_both_ran_and_need_the_policy():
    table = _table()
    assert comparisons([r for r in table if r["policy"] == "fixed"]) == {}
    c = comparisons([r for r in table if not (r["policy"] == "fixed" and r["seed"] == 0)])
    assert list(c) == ["fixed"] and c["fixed"]["scenes"] == 5
    with pytest.raises(ValueError, match="share no scene"):
        paired([r for r in table if (r["policy"] == "cease") == (r["seed"] < 3)], "cease", "fixed")


def test_pooling_refuses_overlapping_scenes_and_different_cells():
    info = {"split": "evaluation", "duration_s": 12.0, "cell": {"ssm": {"k_sigma": 1.0}}}
    table = _table()
    later = [{**r, "seed": r["seed"] + 100} for r in table]
    assert len(pooled([("a", info, table), ("b", info, later)])) == 24
    with pytest.raises(ValueError, match="seed: scene 0 is in both a and b"):
        pooled([("a", info, table), ("b", info, table)])
    for key, value in (("split", "training"), ("cell.ssm.k_sigma", {"ssm": {"k_sigma": 2.0}}), ("duration_s", 15.0)):
        with pytest.raises(ValueError, match=f"{key}: b differs from a"):
            pooled([("a", info, table), ("b", {**info, key.split(".")[0]: value}, later)])
    newer = {**info, "cell": {"ssm": {"k_sigma": 1.0, "own_sigma": 1.0}}}  # a field added since, at its old meaning
    with pytest.raises(ValueError, match=r"cell.ssm.own_sigma: b differs from a \(1.0 vs None\)"):
        pooled([("a", info, table), ("b", newer, later)])
    assert len(pooled([("a", info, table), ("b", newer, later)], ignore=("ssm.own_sigma",))) == 24
    with pytest.raises(ValueError, match="cell.ssm.k_sigma"):  # only what the caller named is ignored
        pooled([("a", info, table), ("b", {**info, "cell": {"ssm": {"k_sigma": 2.0}}}, later)], ("ssm.own_sigma",))


def _write(d, seeds, table):
    d.mkdir()
    (d / "campaign.json").write_text(json.dumps({"split": "evaluation", "duration_s": 12.0, "cell": {}}))
    with (d / "runs.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        w.writerows({**r, "seed": r["seed"] + seeds} for r in table)


def test_the_compare_command_pools_campaign_directories(tmp_path, capsys):
    _write(tmp_path / "a", 10000, _table())
    _write(tmp_path / "b", 10100, _table())
    parser = argparse.ArgumentParser()
    campaign_cli.register(parser.add_subparsers(dest="experiment"))
    out = tmp_path / "compare.json"
    args = parser.parse_args(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)])
    assert args.run(args) == 0
    assert "12 scenes from 2 campaign(s)" in capsys.readouterr().out
    result = json.loads(out.read_text())["cease"]["fixed"]
    assert result["contacts_moving"] == [2, 8] and result["scenes_touched_alone"] == [2, 6]
    for argv, message in ((["--policy", "tcp"], "--policy: tcp"), ([], "is not a finished campaign")):
        args = parser.parse_args(["compare", str(tmp_path / ("a" if argv else "missing")), *argv])
        with pytest.raises(ValueError, match=message):
            args.run(args)

"""A campaign's incidents explained: the runs with a moving contact or an SSM violation replayed with their setting,
each incident tallied by mechanism and part, and a replay that does not find what runs.csv holds flagged."""

import csv
import json

import pytest

from cease_cli.main import main
from cease_model.parts import part_label
from cease_sim.campaign import run_campaign
from cease_sim.campaign.explain import incident_jobs, tally


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("campaign")
    run_campaign(out, 10000, 1, ["static"], 2.0, jobs=1, show=False, params={"ssm.k_sigma": 0.75})
    return out


def _claim(out, violations: int) -> None:
    """runs.csv as if the static run had left ``violations`` SSM violations."""
    with (out / "runs.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    rows[0]["ssm_violations"] = str(violations)
    with (out / "runs.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def test_only_runs_with_incidents_are_replayed_with_the_campaigns_setting(campaign):
    _claim(campaign, 0)
    assert incident_jobs(campaign) == ([], [])
    _claim(campaign, 1)
    jobs, rows = incident_jobs(campaign, {"static"})
    assert [(j.seed, j.policy, j.params, j.duration) for j in jobs] == [
        (10000, "static", (("ssm.k_sigma", 0.75),), 2.0)
    ]
    assert jobs[0].file.endswith("scene-10000.toml") and rows[0]["seed"] == "10000"
    assert incident_jobs(campaign, {"cease"}) == ([], [])


def test_a_replay_that_differs_from_the_campaign_is_flagged(campaign, capsys):
    _claim(campaign, 1)  # the run left none: the replay cannot find it
    assert main(["experiment", "diagnose", str(campaign), "--jobs", "1"]) == 0
    result = json.loads((campaign / "diagnosis.json").read_text())
    assert result["not_replayed"] == 1 and result["runs"][0]["replayed"] is False
    assert result["tally"]["static"]["ssm_violations"]["n"] == len(result["runs"][0]["ssm_violations"])
    assert "differed from runs.csv" in capsys.readouterr().out
    assert main(["experiment", "diagnose", str(campaign / "nothing")]) != 0
    assert "nothing is not a finished campaign" in capsys.readouterr().err


def test_incidents_are_tallied_by_mechanism_and_part():
    hand, body = part_label(0, 2), part_label(1, 0)
    runs = [
        {"policy": "cease", "contacts": [{"why": "tracker", "part": hand, "s": 0.2}], "ssm_violations": []},
        {
            "policy": "cease",
            "contacts": [],
            "ssm_violations": [
                {"why": "reaction", "part": hand, "s": 0.05},
                {"why": "tracker", "part": body, "s": 0.1},
            ],
        },
    ]
    got = tally(runs)["cease"]
    assert got["contacts"] == {"n": 1, "s": 0.2, "why": {"tracker": 1}, "part": {"RH": 1}}
    assert got["ssm_violations"] == {
        "n": 2,
        "s": 0.15,
        "why": {"reaction": 1, "tracker": 1},
        "part": {"RH": 1, "Body": 1},
    }

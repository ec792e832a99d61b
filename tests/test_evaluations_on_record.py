"""The evaluations kept in docs/evaluations (each range's campaign.json, runs.csv and table.txt) still read and pool
with ``cease experiment compare`` — the README's pooled figures come from them — and the SSM-off ablation is kept
apart from the shipped cell's ranges."""

import argparse
import csv
import json
from pathlib import Path

import pytest

from cease_cli import campaign as campaign_cli

KEPT = Path(__file__).resolve().parents[1] / "docs" / "evaluations"
ABLATIONS = ("-ssm-off",)  # ranges run with a --param setting: not the shipped cell


def _compare(dirs: list[Path], tmp_path: Path) -> dict:
    parser = argparse.ArgumentParser()
    campaign_cli.register(parser.add_subparsers(dest="experiment"))
    out = tmp_path / "compare.json"
    args = parser.parse_args(["compare", *map(str, dirs), "--policy", "cease", "--out", str(out)])
    assert args.run(args) == 0
    return json.loads(out.read_text())


def _shipped() -> list[Path]:
    return sorted(d for d in KEPT.iterdir() if d.is_dir() and not d.name.endswith(ABLATIONS))


def test_every_kept_range_is_a_whole_campaign_of_four_policies():
    for d in KEPT.iterdir():
        info = json.loads((d / "campaign.json").read_text())
        with (d / "runs.csv").open(newline="") as f:
            rows = list(csv.DictReader(f))
        assert info["split"] == "evaluation" and info["scenes"] == 100, d.name
        assert {r["policy"] for r in rows} == {"static", "fixed", "tcp", "cease"}, d.name
        assert len(rows) == 400 and len({r["seed"] for r in rows}) == 100, d.name
        assert d.name.split("-")[0] == str(min(int(r["seed"]) for r in rows)), d.name
        assert (d / "table.txt").read_text().startswith("policy"), d.name


def test_the_shipped_cells_ranges_pool_to_their_own_counts(tmp_path, capsys):
    kept = _shipped()
    result = _compare(kept, tmp_path)
    assert result["scenes"] == 100 * len(kept)
    assert f"{100 * len(kept)} scenes from {len(kept)} campaign(s)" in capsys.readouterr().out
    infos = [json.loads((d / "campaign.json").read_text())["policies"] for d in kept]
    for baseline in ("static", "fixed", "tcp"):
        want = [sum(i[p]["contacts_moving"] for i in infos) for p in ("cease", baseline)]
        assert result["cease"][baseline]["contacts_moving"] == want, baseline


def test_the_ssm_off_ablation_is_not_pooled_with_the_shipped_cell(tmp_path):
    ablation = next(d for d in KEPT.iterdir() if d.name.endswith("-ssm-off"))
    with pytest.raises(ValueError, match=r"cell\.params"):
        _compare([_shipped()[0], ablation], tmp_path)

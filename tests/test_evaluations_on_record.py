"""The evaluations kept in docs/evaluations (each range's campaign.json, runs.csv and table.txt) still read and pool
with ``cease experiment compare`` — the README's pooled figures come from them — and ranges that ran different cells
(the SSM-off ablation, a default changed since) are not pooled."""

import argparse
import csv
import json
from pathlib import Path

import pytest

from cease_cli import campaign as campaign_cli

KEPT = Path(__file__).resolve().parents[1] / "docs" / "evaluations"


def _compare(dirs: list[Path], tmp_path: Path) -> dict:
    parser = argparse.ArgumentParser()
    campaign_cli.register(parser.add_subparsers(dest="experiment"))
    out = tmp_path / "compare.json"
    args = parser.parse_args(["compare", *map(str, dirs), "--policy", "cease", "--out", str(out)])
    assert args.run(args) == 0
    return json.loads(out.read_text())


def _by_cell() -> list[list[Path]]:
    """The kept ranges grouped by the cell they ran (campaign.json's ``cell``: parameters, settings), oldest first."""
    groups: dict[str, list[Path]] = {}
    for d in sorted(KEPT.iterdir()):
        cell = json.loads((d / "campaign.json").read_text())["cell"]
        groups.setdefault(json.dumps(cell, sort_keys=True), []).append(d)
    return list(groups.values())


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


def test_the_ranges_of_one_cell_pool_to_their_own_counts(tmp_path, capsys):
    for group in _by_cell():
        result = _compare(group, tmp_path)
        assert result["scenes"] == 100 * len(group)
        assert f"{100 * len(group)} scenes from {len(group)} campaign(s)" in capsys.readouterr().out
        infos = [json.loads((d / "campaign.json").read_text())["policies"] for d in group]
        for baseline in ("static", "fixed", "tcp"):
            want = [sum(i[p]["contacts_moving"] for i in infos) for p in ("cease", baseline)]
            assert result["cease"][baseline]["contacts_moving"] == want, (group, baseline)


def test_ranges_of_different_cells_are_not_pooled(tmp_path):
    groups = _by_cell()
    assert len(groups) > 1  # the SSM-off ablation at least
    for other in groups[1:]:
        with pytest.raises(ValueError, match=r"^cell\."):  # the field that differs, named
            _compare([groups[0][0], other[0]], tmp_path)


def test_pooling_ranges_that_ran_different_code_says_so(tmp_path, capsys):
    """14400 is the first kept range whose campaign.json names its commit; 14300 ran the same parameters with the
    code before the braking fixes — they pool (one cell), and the command says the code was not one."""
    result = _compare([KEPT / "14300", KEPT / "14400"], tmp_path)
    assert result["scenes"] == 200
    printed = capsys.readouterr().out
    assert "note: the campaigns ran different code (14300 not recorded, 14400 272d3f7a)" in printed
    _compare([KEPT / "14400"], tmp_path)
    assert "different code" not in capsys.readouterr().out

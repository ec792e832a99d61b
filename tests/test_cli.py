import json
import subprocess
import sys

import pytest

from cease_cli.main import main


def test_bench_coos_prints_json_figures():
    out = subprocess.run(
        [sys.executable, "-m", "cease_cli.main", "bench", "coos", "--json", "--cycles", "5", "--warmup", "1"],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    figures = json.loads(out.stdout)
    assert set(figures) >= {"median_ms", "p99_ms", "candidates", "cycles"}
    assert figures["cycles"] == 5
    assert figures["candidates"] >= 60  # at least 30 per rig
    assert 0 < figures["median_ms"] <= figures["p99_ms"]


def test_bench_ssm_times_the_step_against_the_step_before(capsys):
    assert main(["bench", "ssm", "--points", "600", "--steps", "6", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)["600"]
    assert figures["owners_same"] and figures["scales_differing"] == 0  # the same decisions, to the last bit
    assert 0 < figures["owned"] < 600  # points of the tracked person's parts and of no one's
    assert (
        figures["driver_step_ms"]["p99"] >= figures["driver_step_ms"]["p50"] >= 0
        and "present_stop_step_ms" in figures
        and "reference_step_ms" in figures
        and "scale_only_step_ms" in figures
    )


def test_bad_arguments_get_a_clear_error(capsys):
    assert main(["bench", "coos", "--cycles", "0"]) == 2
    assert "--cycles" in capsys.readouterr().err
    assert main(["bench", "ssm", "--points", "100,-1"]) == 2
    assert "--points" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["bench", "nothing"])


def test_every_command_has_a_help_that_prints():
    """`cease <area> [<command> …] --help` formats for every command (a stray `%` in a help string breaks it)."""
    import argparse

    from cease_cli.main import build_parser

    def walk(parser: argparse.ArgumentParser, path: str) -> list[str]:
        parser.format_help()
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        return [path] + [p for s in subs for name, child in s.choices.items() for p in walk(child, f"{path} {name}")]

    paths = walk(build_parser(), "cease")
    assert {"cease bench ros2", "cease experiment campaign", "cease arm"} <= set(paths)

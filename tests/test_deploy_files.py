"""Every deploy file and scenario shipped in deploy/ loads and validates."""

from pathlib import Path

import pytest

from cease_runtime.deploy import load_deploy
from cease_sim.scenario import load_scenario

DEPLOY = Path(__file__).resolve().parents[1] / "deploy"


@pytest.mark.parametrize("path", sorted(DEPLOY.glob("*.toml")), ids=lambda p: p.name)
def test_deploy_file_loads(path):
    deploy = load_deploy(path)
    assert deploy.hosts and all(h.services for h in deploy.hosts)
    assert deploy.planner == any(s.name == "arm_planner" for h in deploy.hosts for s in h.services)


@pytest.mark.parametrize("path", sorted((DEPLOY / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_scenario_loads(path):
    assert load_scenario(str(path)).duration > 0

"""Shared fixtures: the arm model and the default COOS planner are built once per test session."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

from cease_model.arm import ArmModel, load_jaka_zu7
from cease_model.cell import default_coos
from cease_model.coos import Coos

# Deterministic property tests: the same examples on every run and machine.
settings.register_profile("deterministic", derandomize=True, deadline=None)
settings.load_profile("deterministic")


@pytest.fixture(scope="session", autouse=True)
def grid_cache_dir(tmp_path_factory: pytest.TempPathFactory) -> None:
    """The grid cache in the session's temporary folder (services started by tests inherit it), not the user's."""
    os.environ["CEASE_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile the numba kernels once (and cache them) before any test starts processes that use them."""
    from cease_model.compiled import warm_up

    warm_up()


@pytest.fixture(scope="session")
def arm() -> ArmModel:
    return load_jaka_zu7()


@pytest.fixture(scope="session")
def coos() -> Coos:
    return default_coos()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)

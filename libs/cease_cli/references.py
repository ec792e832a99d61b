"""The frozen reference implementations kept in ``tests/`` (``coos_reference``, ``ssm_reference``), which the
benchmarks time beside today's code when run from a source tree."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType


def source_tree_module(name: str) -> ModuleType | None:
    """``tests/<name>.py`` (a frozen reference implementation) when run from a source tree, else None."""
    path = Path(__file__).resolve().parents[2] / "tests" / f"{name}.py"
    if not path.is_file():
        return None
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module

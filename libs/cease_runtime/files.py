"""Reading the project's TOML files (scenarios, deploy files, calibrations) with errors that name the file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The table in ``path``; ``ValueError("<what>: no file …")`` or ``("<what> <path>: not TOML: …")``."""
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{what}: no file {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{what} {path}: not TOML: {exc}") from None

"""``cease`` entry point: argparse with one subcommand module per area (``bench``, later ``experiment``, …).

Only the module of the command named is imported (some pull in heavy libraries); ``cease --help`` imports them all.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

AREAS = ("bench", "experiment", "distributed", "demo", "servo", "arm", "camera", "certs", "check")
# the commands of an area whose name is not the command's
COMMANDS = {"router": "distributed", "service": "distributed", "launch": "distributed", "echo": "distributed"}
COMMANDS |= {"monitor": "distributed"} | {area: area for area in AREAS if area != "distributed"}


def _area(name: str) -> ModuleType:
    """The module of an area (spelled-out imports: the import graph sees them)."""
    match name:
        case "bench":
            from . import bench as module
        case "experiment":
            from . import experiment as module
        case "distributed":
            from . import distributed as module
        case "demo":
            from . import demo as module
        case "servo":
            from . import servo as module
        case "arm":
            from . import arm as module
        case "camera":
            from . import camera as module
        case "certs":
            from . import certs as module
        case _:
            from . import check as module
    return module


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with every command, or with the area of ``command`` only."""
    parser = argparse.ArgumentParser(prog="cease", description="CEASE on Zenoh: active-sense safety for cobots")
    sub = parser.add_subparsers(dest="command", required=True)
    for area in AREAS if command is None else (COMMANDS[command],):
        _area(area).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv[0] if argv and argv[0] in COMMANDS else None).parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ValueError as exc:
        print(f"cease {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

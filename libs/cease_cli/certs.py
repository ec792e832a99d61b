"""``cease certs``: a cell CA, certificates and mutual-TLS + access-control Zenoh configs for a deployment."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    certs = sub.add_parser("certs", help="make the cell CA, certificates and secure Zenoh configs (for testing)")
    certs.add_argument("config", type=Path, help="the deploy file")
    certs.add_argument("--out", type=Path, default=None, help="folder (default: the deploy file's `security`)")
    certs.add_argument(
        "--observer", action="append", default=[], metavar="NAME@HOST", help="a watch-only identity (repeatable)"
    )
    certs.set_defaults(run=run_certs)


def run_certs(args: argparse.Namespace) -> int:
    from cease_runtime.deploy import load_deploy
    from cease_runtime.security import write_security

    deploy = load_deploy(args.config)
    out = args.out or deploy.security
    if out is None:
        raise ValueError(f"--out: {args.config} has no `security` folder; name one")
    written = write_security(deploy, out, args.observer)
    print(f"wrote the CA, {len(written)} certificates and configs to {out}")
    return 0

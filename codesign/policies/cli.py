"""``python -m codesign.policies``: make, ship and list the universal policies
(:mod:`codesign.policies`)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from codesign import cli, policies
from codesign.rundir import RunDir


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m codesign.policies make|ship|list``: see ``--help``."""
    parser = argparse.ArgumentParser(
        prog="python -m codesign.policies", description=policies.__doc__
    )
    sub = parser.add_subparsers(dest="command", required=True)
    m = sub.add_parser(
        "make",
        help="train an env's universal policy by its committed command (continuing the run in "
        "--out if it is there), then ship it",
    )
    m.add_argument("env_id", choices=sorted(policies.COMMANDS))
    m.add_argument("--out", required=True, help="the run directory of the training")
    s = sub.add_parser("ship", help="copy a finished run's policy into the package")
    s.add_argument("run_dir")
    sub.add_parser("list", help="the env ids with a shipped universal policy")
    args = parser.parse_args(argv)
    if args.command == "list":
        for env_id in policies.shipped():
            where = policies.path(env_id)
            print(f"{env_id}\t{policies.size(where):,} bytes\t{where}")
        return 0
    run_dir = args.out if args.command == "make" else args.run_dir
    if args.command == "make" and not RunDir(run_dir).is_finished:
        resume = ["--resume"] if RunDir(run_dir).has_config else []
        if code := cli.main(policies.command(args.env_id, run_dir) + resume):
            return code
    try:
        dest = policies.ship(run_dir)
    except (ValueError, OSError) as err:
        print(f"python -m codesign.policies: error: {err}", file=sys.stderr)
        return 2
    print(f"shipped {run_dir} as {dest} ({policies.size(dest):,} bytes)")
    return 0

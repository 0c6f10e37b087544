"""The ``walktraj`` command line.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` (taking the parsed args, returning an exit code).
A user error (bad file, bad option) exits with status 2 and a one-line message, no traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ["info", "fetch", "process", "batch", "add", "steps", "heading", "track"]


class UserError(Exception):
    """An error the user can fix; printed as one line."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="walktraj", description="Walking trajectories from smartphone logs.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return p


def main(argv=None) -> int:
    from ..datasets import DataError
    from ..ingest import LogFormatError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UserError, LogFormatError, DataError, FileNotFoundError, IsADirectoryError, PermissionError) as e:
        print(f"walktraj {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("walktraj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # python -m walktraj.cli
    sys.exit(main())

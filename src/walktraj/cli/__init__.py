"""The ``walktraj`` command line.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``,
which adds its parser and sets ``func`` (taking the parsed args, returning an exit code).
A user error (bad file, bad option) exits with status 2 and a one-line message, no traceback.
An unexpected error (a bug) exits with status 1 and one line too; ``WALKTRAJ_DEBUG=1`` shows
its traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import re
import sys

#: Subcommand modules, in the order ``--help`` lists them.
COMMANDS = ["info", "fetch", "process", "batch", "add", "remove", "steps", "heading", "track"]

#: Exit status after the reader of our output went away (``walktraj ... | head``): 128 + SIGPIPE,
#: what a shell reports for a command killed by a broken pipe.
EXIT_BROKEN_PIPE = 141

#: A ``--gps-outage`` value with a negative start (``-10:5``). argparse takes any word starting
#: with "-" that is not a plain number for an option, and would answer "expected at least one
#: argument"; such a value is passed on as ``--gps-outage=-10:5`` so that its own check explains.
_NEGATIVE_SPAN = re.compile(r"^-[0-9.]")


class UserError(Exception):
    """An error the user can fix; printed as one line."""


def repairs_line(repairs) -> str:
    """``repairs: ...`` on one line, every repair the reader made (``Repair`` objects or their
    dicts in ``summary.json``), or ``repairs: none``: a command that uses a log says what was
    changed in it, as ``info`` does, so that dropping half a walk is never silent."""
    parts = []
    for r in repairs:
        d = r if isinstance(r, dict) else vars(r)
        parts.append(f"{d['stream']}: {d['kind']} x{d['count']} ({d['detail']})")
    return "repairs: " + ("; ".join(parts) if parts else "none")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    p = argparse.ArgumentParser(prog="walktraj", description="Walking trajectories from smartphone logs.")
    p.add_argument("--version", action="version", version=f"walktraj {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return p


def _outage_words(argv: list[str]) -> list[str]:
    """``argv`` with each negative ``--gps-outage`` span joined to its option (see _NEGATIVE_SPAN)."""
    out, in_outage = [], False
    for a in argv:
        if a == "--gps-outage":
            in_outage = True
        elif in_outage and _NEGATIVE_SPAN.match(a) and ":" in a:
            if out and out[-1] == "--gps-outage":  # that option would be left with no value
                out.pop()
            a = f"--gps-outage={a}"
        elif a.startswith("-"):
            in_outage = False
        out.append(a)
    return out


def main(argv=None) -> int:
    from ..datasets import DataError
    from ..ingest import LogFormatError

    parser = build_parser()
    args = parser.parse_args(_outage_words(list(sys.argv[1:] if argv is None else argv)))
    try:
        rc = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return rc
    except BrokenPipeError:
        # The reader (head, less) stopped reading: not an error of ours. Python would still try to
        # flush stdout at exit and print a traceback; point it at /dev/null first.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (UserError, LogFormatError, DataError) as e:
        print(f"walktraj {args.command}: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a missing, unreadable or unwritable file or folder
        from ..pipeline import os_error_line

        print(f"walktraj {args.command}: error: {os_error_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("walktraj: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # a bug: still one line, and how to see more
        if os.environ.get("WALKTRAJ_DEBUG"):
            raise
        msg = str(e).replace("\n", " ").strip()[:300]
        print(f"walktraj {args.command}: internal error ({type(e).__name__}: {msg}); please report it "
              "(WALKTRAJ_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":  # python -m walktraj.cli
    sys.exit(main())

"""``walktraj add LOG --id ID [--title T] [--gyro-calibration F] [--compass-calibration F] [--replace]``."""
from __future__ import annotations

from pathlib import Path

from . import UserError


def register(sub) -> None:
    p = sub.add_parser("add", help="add your own walk to the local manifest data/local.toml (shown in the next book build)")
    p.add_argument("log", type=Path, help="log file, zip, or folder of per-sensor CSVs")
    p.add_argument("--id", dest="walk_id", required=True, metavar="ID",
                   help="walk id: lower-case letters and digits, words joined by single dashes (e.g. my-walk-2026)")
    p.add_argument("--title", help="title shown in the book (default: the id)")
    p.add_argument("--gyro-calibration", type=Path, metavar="F", help="log of the phone lying still")
    p.add_argument("--compass-calibration", type=Path, metavar="F", help="log of the phone waved in a figure eight")
    p.add_argument("--replace", action="store_true", help="replace the local walk of this id (which must exist)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..calibration import CalibrationError
    from ..manifest_edit import add_local_walk
    from ..safety import UnsafeInput

    try:
        path = add_local_walk(args.walk_id, args.log, title=args.title, gyro_calibration=args.gyro_calibration,
                              compass_calibration=args.compass_calibration, replace=args.replace)
    except (UnsafeInput, CalibrationError) as e:
        raise UserError(str(e)) from None
    print(f"{'replaced' if args.replace else 'added'} {args.walk_id} ({args.log.resolve()}) in {path}")
    print("next: build the book (python3 run.py book); every chapter and the gallery then show it")
    return 0

"""Options shared by ``process`` and ``batch``; ``--step-length`` also for ``steps`` and ``track``,
the trimming options also for ``track``."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from .. import steps as _steps


def step_length(text: str):
    """A step-length choice (``steps.STEP_LENGTH_CHOICES``) or a length in metres (0.2-2.5 m: a
    human step)."""
    name = text.strip().lower()
    if name in _steps.STEP_LENGTH_CHOICES:
        return name
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(_steps.STEP_LENGTH_CHOICES)} or a length in "
                                         f"metres, not {text!r}") from None
    if not (0.2 <= v <= 2.5):
        raise argparse.ArgumentTypeError(f"a step length of {v} m is not a human step (0.2-2.5 m)")
    return v


STEP_LENGTH_HELP = ("step length: auto (default: Weinberg's model, its constant fitted on the log's good GPS "
                    "when it has some), gps (insist on that fit), weinberg (default constant "
                    f"{_steps.WEINBERG_K_DEFAULT:g}), thesis-program ({_steps.THESIS_STEP_PROGRAM_M:.2f} m), "
                    f"thesis-text ({_steps.THESIS_STEP_TEXT_M:.2f} m), or a length in metres (0.2-2.5)")


def add_step_length_option(p, *aliases: str) -> None:
    """``--step-length MODEL|METRES``, the same in every command that turns steps into distance."""
    p.add_argument("--step-length", *aliases, dest="step_length", type=step_length, default="auto",
                   metavar="MODEL|METRES", help=STEP_LENGTH_HELP)


def metres(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a distance in metres, not {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a distance >= 0 m, not {text!r}")
    return v


def method_name(method: str) -> str:
    """The track method of a ``--method`` value: ``default`` is ``ekf``, as ``steps`` and
    ``heading`` call their non-thesis method ``default``."""
    return "ekf" if method == "default" else method


def add_trim_options(p) -> None:
    """``--trim-start/--trim-end METRES``: hide the first / last stretch of every track (privacy)."""
    p.add_argument("--trim-start", type=metres, default=0.0, metavar="METRES",
                   help="hide the first METRES of every track on maps and exports (e.g. a home address)")
    p.add_argument("--trim-end", type=metres, default=0.0, metavar="METRES",
                   help="hide the last METRES of every track on maps and exports")


def add_processing_options(p) -> None:
    p.add_argument("--gyro-calibration", type=Path, metavar="F",
                   help="log of the phone lying still for ~15 s (gives the gyro bias)")
    p.add_argument("--compass-calibration", type=Path, metavar="F",
                   help="log of the phone waved in a figure eight (calibrates the magnetometer)")
    add_step_length_option(p)
    p.add_argument("--method", choices=["pdr", "thesis", "ekf", "default"], default="ekf",
                   help="ekf (default; 'default' is the same): a Kalman filter with the default step detector, for a "
                        "phone held any way; pdr: gyro heading and steps only, the GPS used just to place and turn the "
                        "start; thesis: the thesis' fusion "
                        "(GPS speed, phone heading) and roll-peak steps, as its program did them (meant for a "
                        "level phone, top forward)")
    p.add_argument("--no-figures", action="store_true", help="skip the chapter figures (faster)")
    add_trim_options(p)


def options_from(args, out_dir: Path, walk_id=None, title=None):
    from ..pipeline import ProcessOptions

    return ProcessOptions(out_dir=out_dir, walk_id=walk_id, title=title,
                          gyro_calibration=args.gyro_calibration, compass_calibration=args.compass_calibration,
                          step_length=args.step_length, method=method_name(args.method),
                          trim_start_m=args.trim_start, trim_end_m=args.trim_end, figures=not args.no_figures)

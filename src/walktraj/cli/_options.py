"""Options shared by ``process`` and ``batch`` (and the trimming options, for ``track``)."""
from __future__ import annotations

import argparse
import math
from pathlib import Path


def step_length(text: str):
    """``auto`` or a step length in metres (0.2-2.5 m: a human step)."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'auto' or a length in metres, not {text!r}") from None
    if not (0.2 <= v <= 2.5):
        raise argparse.ArgumentTypeError(f"a step length of {v} m is not a human step (0.2-2.5 m)")
    return v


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
    p.add_argument("--step-length", type=step_length, default="auto", metavar="auto|METRES",
                   help="step length in metres, or auto to estimate it per step (default auto)")
    p.add_argument("--method", choices=["thesis", "ekf", "default"], default="ekf",
                   help="ekf (default; 'default' is the same): a Kalman filter with the default step detector, for a "
                        "phone held any way; thesis: the thesis' fusion (GPS speed, phone heading) and "
                        "roll-peak steps, as its program did them (meant for a level phone, top forward)")
    p.add_argument("--no-figures", action="store_true", help="skip the chapter figures (faster)")
    add_trim_options(p)


def options_from(args, out_dir: Path, walk_id=None, title=None):
    from ..pipeline import ProcessOptions

    return ProcessOptions(out_dir=out_dir, walk_id=walk_id, title=title,
                          gyro_calibration=args.gyro_calibration, compass_calibration=args.compass_calibration,
                          step_length=args.step_length, method=method_name(args.method),
                          trim_start_m=args.trim_start, trim_end_m=args.trim_end, figures=not args.no_figures)

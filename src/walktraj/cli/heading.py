"""``walktraj heading LOG [--compass-calibration F] [--method M] [--json]``: compass heading of a walk.

Prints the calibration used (3-D, 2-D or none, and why), the declination and where it came from,
disturbed spans, and, when the log has the phone's own heading, the median and 95th percentile
absolute difference from the phone's magnetic heading.
"""
from __future__ import annotations

import json

from . import UserError

#: Fewest magnetometer samples a heading is computed from (what
#: :func:`walktraj.magnetometer.compass_heading` itself requires).
MIN_MAG_SAMPLES = 10


def register(sub) -> None:
    p = sub.add_parser("heading", help="compass heading: calibration, declination, difference from the phone's heading")
    p.add_argument("log", help="log file, zip or folder")
    p.add_argument("--compass-calibration", metavar="F", help="a separate compass-calibration log (figure-eight waving)")
    p.add_argument("--method", choices=("default", "thesis", "raw"), default="default",
                   help="default: chosen calibration, tilt compensated, WMM declination; thesis: the thesis' "
                        "program (87 degree offset, 12.33 degree declination); raw: atan2(-mx, my)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..calibration import CalibrationError, load_calibration
    from ..ingest import load
    from ..magnetometer import compass_heading
    from . import repairs_line

    walk = load(args.log)
    if walk.mag is None:
        raise UserError(f"{args.log}: the log has no magnetometer stream")
    if len(walk.mag) < MIN_MAG_SAMPLES:
        raise UserError(f"{args.log}: too short: {len(walk.mag)} magnetometer samples over "
                        f"{walk.mag.duration_s:.1f} s; a heading needs at least {MIN_MAG_SAMPLES}")
    try:
        c = load_calibration(args.compass_calibration, "compass_calibration")
    except CalibrationError as e:
        raise UserError(str(e)) from None
    cal = c.walk if c is not None else None
    try:
        ch = compass_heading(walk, calibration_walk=cal, method=args.method)
    except ValueError as e:  # the compass' own checks: a sentence naming the log
        raise UserError(str(e) if str(args.log) in str(e) else f"{args.log}: {e}") from None
    s = ch.summary(walk.heading)
    s["source"] = walk.source
    s["has_phone_heading"] = walk.heading is not None
    s["repairs"] = [vars(r) for r in walk.repairs]
    if args.json:
        print(json.dumps(s))
        return 0
    print(f"{walk.source}  (method {s['method']})")
    print(f"  {repairs_line(walk.repairs)}")
    # "none" is said by the reason itself ("no calibration: ...")
    cal = "" if s["calibration"] == "none" else f"{s['calibration']}: "
    print(f"  calibration: {cal}{s['reason']}")
    print(f"  declination: {s['declination_deg']:+.2f} deg ({s['declination_source']})")
    if s["model_total_uT"] is not None:
        print(f"  field: median {s['field_median_uT']:.1f} µT, inclination {s['dip_median_deg']:.1f} deg "
              f"(model {s['model_total_uT']:.1f} µT, {s['model_inclination_deg']:.1f} deg)")
    else:
        print(f"  field: median {s['field_median_uT']:.1f} µT, inclination {s['dip_median_deg']:.1f} deg (no model)")
    sp = s["disturbed_spans"]
    print(f"  disturbed: {100 * s['disturbed_fraction']:.1f}% of samples in {len(sp)} span(s)"
          + (": " + ", ".join(f"{a:.1f}-{b:.1f} s" for a, b in sp[:8]) + (" ..." if len(sp) > 8 else "") if sp else ""))
    if s["median_abs_diff_deg"] is not None:
        print(f"  vs the phone's magnetic heading ({s['n_compared']} updates): median |diff| "
              f"{s['median_abs_diff_deg']:.2f} deg, 95th percentile {s['p95_abs_diff_deg']:.2f} deg, "
              f"median diff {s['bias_deg']:+.2f} deg")
    else:
        print("  the log has no phone heading to compare with")
    return 0

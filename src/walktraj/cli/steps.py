"""``walktraj steps LOG [--method thesis|default] [--length MODEL] [--json]``: steps, cadence, distance."""
from __future__ import annotations

import json

import numpy as np


def register(sub) -> None:
    p = sub.add_parser("steps", help="count steps; print cadence, walking time, step length and distance")
    p.add_argument("log", help="log file, zip or folder")
    p.add_argument("--method", choices=["default", "thesis"], default="default",
                   help="step detector: 'thesis' = roll-angle peaks as the thesis' program; "
                        "'default' = vertical acceleration within walking segments (default)")
    p.add_argument("--length", choices=["auto", "thesis-program", "thesis-text", "weinberg", "gps"], default="auto",
                   help="step length model; 'auto' = Weinberg calibrated on the log's GPS when it has good "
                        "fixes, else Weinberg with the default constant")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def run(args) -> int:
    from .. import steps
    from ..ingest import load
    from . import UserError, repairs_line

    walk = load(args.log)
    try:
        r = steps.detect_steps(walk, method=args.method)
    except ValueError as e:  # e.g. too few accelerometer samples: says which file
        raise UserError(str(e)) from None
    model, k = args.length, None
    if model == "auto":
        fit = steps.calibrate_weinberg(walk, r)
        model, k = ("gps", fit.k) if fit is not None else ("weinberg", steps.WEINBERG_K_DEFAULT)
    elif model == "gps":
        fit = steps.calibrate_weinberg(walk, r)
        if fit is None:
            raise UserError(f"{args.log}: no GPS stretch good enough to calibrate the step length "
                            f"(horizontal accuracy <= {steps.GOOD_GPS_ACC_M:g} m for {steps.MIN_GPS_STRETCH_S:g} s)")
        k = fit.k
    elif model == "weinberg":
        k = steps.WEINBERG_K_DEFAULT
    lengths = steps.step_lengths(walk, r, "weinberg" if model == "gps" else model, k=k)
    dist = float(np.sum(lengths))
    mean_len = float(np.mean(lengths)) if r.count else float("nan")
    out = {
        "source": walk.source,
        "method": r.method,
        "count": r.count,
        "cadence_hz": round(r.cadence_hz, 4) if np.isfinite(r.cadence_hz) else None,
        "walking_time_s": round(r.walking_time_s, 3),
        "walking": [[round(a, 3), round(b, 3)] for a, b in r.walking],
        "step_length_model": model,
        "weinberg_k": None if k is None else round(k, 4),
        "step_length_m": round(mean_len, 4) if np.isfinite(mean_len) else None,
        "distance_m": round(dist, 2),
        "pedometer_steps": walk.pedometer.count if walk.pedometer is not None else None,
        "step_times_s": [round(float(x), 4) for x in r.times_s],
        "repairs": [vars(x) for x in walk.repairs],
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{walk.source}\n  {repairs_line(walk.repairs)}\n  method {r.method}: {r.count} steps")
    cad = f"{r.cadence_hz:.3f} Hz ({60 * r.cadence_hz:.1f} steps/min)" if np.isfinite(r.cadence_hz) else "-"
    print(f"  cadence {cad}, walking {r.walking_time_s:.1f} s in {len(r.walking)} segment(s)")
    kk = f", K = {k:.3f}" if k is not None else ""
    print(f"  step length {model}{kk}: mean {mean_len:.3f} m" if r.count else f"  step length {model}{kk}: no steps")
    print(f"  distance {dist:.1f} m")
    if walk.pedometer is not None:
        print(f"  phone pedometer: {walk.pedometer.count} steps")
    return 0

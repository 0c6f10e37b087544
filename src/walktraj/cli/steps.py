"""``walktraj steps LOG [--method thesis|default] [--step-length MODEL|METRES] [--json]``: steps, cadence, distance."""
from __future__ import annotations

import json

import numpy as np


def register(sub) -> None:
    from ._options import add_step_length_option

    p = sub.add_parser("steps", help="count steps; print cadence, walking time, step length and distance")
    p.add_argument("log", help="log file, zip or folder")
    p.add_argument("--method", choices=["default", "thesis"], default="default",
                   help="step detector: 'thesis' = roll-angle peaks as the thesis' program; "
                        "'default' = vertical acceleration within walking segments (default)")
    # --length: this command's earlier name for it, still accepted
    add_step_length_option(p, "--length")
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
    try:
        sl = steps.resolve_step_lengths(walk, r, args.step_length)
    except ValueError as e:  # "gps" without a good GPS stretch: names the log
        raise UserError(str(e)) from None
    lengths, model, k = sl.lengths_m, sl.model, sl.k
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
        "step_length_label": sl.label,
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
    print(f"  step length ({sl.label}{kk}): mean {mean_len:.3f} m" if r.count else f"  step length ({sl.label}{kk}): no steps")
    print(f"  distance {dist:.1f} m")
    if walk.pedometer is not None:
        print(f"  phone pedometer: {walk.pedometer.count} steps")
    return 0

"""``walktraj track LOG [--method pdr|thesis|ekf] ...``: a walk's trajectory, as a map, files or JSON.

``--gps-outage START_S:END_S`` (repeatable, several per flag) withholds the GPS fixes in those
spans (seconds from the log's first sample) from the fusion, and the step length and initial
heading are fitted on the kept fixes only (``fusion.withhold_fixes``), and a withheld first fix
(the local plane's origin) does not place the track: it starts from the first kept fix. ``--json``
prints one object with ``method``, ``label``, ``distance_m``, ``points``, ``georeferenced``,
``details`` (what the method used: steps, fixes, ``step_length`` or ``step_length_note``, notes)
and ``track``, a list of ``[t_s, lat, lon]`` (empty when the log has no
GPS fix to put the track on the earth; ``track_enu`` then holds ``[t_s, east_m, north_m]``),
``origin`` (the local plane's, the first GPS fix; with ``--trim-start/--trim-end`` the first point
shown instead, so the hidden start is not given away) and ``repairs`` (what the reader changed).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from . import UserError


def outage(text: str) -> tuple[float, float]:
    """``START_S:END_S`` in seconds, 0 <= start < end."""
    import argparse

    parts = text.split(":")
    try:
        if len(parts) != 2:
            raise ValueError
        a, b = float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START_S:END_S in seconds, e.g. 60:120, not {text!r}") from None
    if not (math.isfinite(a) and math.isfinite(b)) or a < 0 or b <= a:
        raise argparse.ArgumentTypeError(f"outage {text!r}: need 0 <= START_S < END_S")
    return a, b


def register(sub) -> None:
    from ._options import add_step_length_option, add_trim_options

    p = sub.add_parser("track", help="trajectory of a walk: gyro dead reckoning, the thesis' fusion or the EKF")
    p.add_argument("log", help="log file, zip or folder")
    p.add_argument("--method", choices=("pdr", "thesis", "ekf", "default"), default="ekf",
                   help="pdr: gyro + steps only; thesis: the thesis' fusion (GPS speed, phone heading, "
                        "alpha 0.8); ekf: extended Kalman filter (default; 'default' is the same)")
    p.add_argument("--gyro-calibration", type=Path, metavar="F", help="log of the phone lying still (gyro bias)")
    p.add_argument("--compass-calibration", type=Path, metavar="F",
                   help="log of the phone waved in a figure eight (magnetometer calibration)")
    add_step_length_option(p)
    p.add_argument("--gps-outage", type=outage, nargs="+", action="extend", default=[], metavar="START_S:END_S",
                   help="withhold the GPS fixes in this span (s from the log's first sample); repeatable")
    p.add_argument("--map", type=Path, metavar="F.html", help="write a folium map (standalone HTML)")
    p.add_argument("--geojson", type=Path, metavar="F", help="write the track as GeoJSON")
    p.add_argument("--gpx", type=Path, metavar="F", help="write the track as GPX 1.1")
    p.add_argument("--title", help="title shown on the map (default the log's file name)")
    add_trim_options(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)


def _load_cal(path, role: str):
    from ..calibration import CalibrationError, load_calibration

    try:
        c = load_calibration(path, role)
    except CalibrationError as e:
        raise UserError(str(e)) from None
    return None if c is None else c.walk


def _check_outages(outages, walk, log) -> None:
    """Refuse a ``--gps-outage`` that starts after the log has ended (it would withhold nothing)."""
    ends = [s.t[-1] for s in (walk.accel, walk.gyro, walk.gps) if s is not None and len(s)]
    end = float(max(ends))
    for a, b in outages:
        if a >= end:
            raise UserError(f"--gps-outage {a:g}:{b:g} starts after the end of {log} ({end:.1f} s from its first "
                            "sample): it would withhold nothing")


def run(args) -> int:
    import numpy as np

    from .. import export, fusion, maps, steps
    from ..ingest import load
    from ..pipeline import trim_track
    from . import repairs_line
    from ._options import method_name

    method = method_name(args.method)
    walk = load(args.log)
    if walk.gyro is None or len(walk.gyro) < 2:
        raise UserError(f"{args.log}: the log has no gyroscope stream, so no track can be dead-reckoned")
    _check_outages(args.gps_outage, walk, args.log)
    # an outage from 0 s runs from the log's start: it also takes a fix at 0 s or before the first
    # sample (SensorLog may log one a second early), which the (start, end] spans would keep
    outs = [(-math.inf if a == 0 else a, b) for a, b in args.gps_outage]
    gcal = _load_cal(args.gyro_calibration, "gyro_calibration")
    ccal = _load_cal(args.compass_calibration, "compass_calibration")
    try:
        src = fusion.prepare(walk, gcal, ccal, thesis=method == "thesis")
        sl = None
        if method == "thesis":
            # no step length is fitted for it; its fallback initial heading is, on the kept fixes
            src = fusion.withhold_fixes(src, outs)
        elif src.steps is not None and src.steps.count:
            # the step lengths (and the initial heading) from the fixes kept only
            sl = steps.resolve_step_lengths(fusion.kept_walk(walk, outs), src.steps, args.step_length)
            src = fusion.withhold_fixes(src, outs, lengths_m=sl.lengths_m)
        res = fusion.run_track(walk, method, gcal, ccal, gps_outages=outs, sources=src)
        if sl is not None:
            res.details["step_length"] = sl.label
        elif method == "thesis" and args.step_length != "auto":
            res.details["step_length_note"] = (f"the thesis fusion runs on {res.details.get('speed')}: "
                                               "--step-length does not change it")
    except ValueError as e:  # e.g. too short: the message names the log (walk.source) already
        msg = str(e)
        raise UserError(msg if walk.source in msg or str(args.log) in msg else f"{args.log}: {msg}") from None
    tr = res.track
    title = args.title if args.title is not None else Path(args.log).name
    wants_geo = args.map or args.geojson or args.gpx
    trimmed = bool(args.trim_start or args.trim_end)
    if res.lat is None:
        if wants_geo:
            raise UserError(f"{args.log}: the log has no GPS fix, so the track cannot be put on a map or "
                            "exported in latitude/longitude (use --json for the local east/north track)")
        shown = None
    else:
        shown = trim_track(res.lat, res.lon, tr.t, args.trim_start, args.trim_end)
        if trimmed and not shown.keep.any() and wants_geo:
            raise UserError(f"--trim-start {args.trim_start:g} and --trim-end {args.trim_end:g} hide the whole "
                            f"track ({shown.length_m:.0f} m of path): nothing to write; trim less")
    label = tr.label or method
    if shown is not None:
        layers = {label: (shown.lat, shown.lon, shown.t)}
        if args.geojson:
            # the log's name, not its path (which may hold a user name) in a file meant for sharing
            export.write_geojson(args.geojson, layers, {"method": method, "source": Path(args.log).name})
        if args.gpx:
            export.write_gpx(args.gpx, layers, start_utc=walk.meta.start_utc, name=title)
        if args.map:
            gps = walk.gps if walk.gps is not None and len(walk.gps) else None
            if gps is not None and trimmed:
                g = trim_track(gps.lat, gps.lon, gps.t, args.trim_start, args.trim_end)
                gps = gps.select(g.keep)
            note = f"method {method}"
            if args.gps_outage:
                note += "; GPS withheld " + ", ".join(f"{a:g}-{b:g} s" for a, b in args.gps_outage)
            maps.save_map(maps.walk_map(title, gps=gps, tracks={label: (shown.lat, shown.lon)}, note=note), args.map)
    if args.json:
        # With a trim the plane's origin (the first GPS fix) is the hidden start itself: the first
        # point shown stands in for it, or none when nothing is shown.
        if shown is not None and trimmed:
            origin = [float(shown.lat[0]), float(shown.lon[0])] if len(shown.lat) else None
        else:
            origin = list(tr.origin) if tr.origin else None
        out = {"method": method, "label": label, "distance_m": round(float(res.distance_m), 3),
               "points": int(len(tr)), "georeferenced": res.lat is not None,
               "origin": origin,
               "track": ([[round(float(t), 3), round(float(a), 7), round(float(b), 7)]
                          for t, a, b in zip(shown.t, shown.lat, shown.lon)] if shown is not None else []),
               "repairs": [vars(r) for r in walk.repairs],
               "details": _jsonable(res.details)}
        if res.lat is None:
            out["track_enu"] = [[round(float(t), 3), round(float(e), 3), round(float(n), 3)]
                                for t, e, n in zip(tr.t, tr.east_m, tr.north_m)]
        print(json.dumps(out))
        return 0
    print(f"{args.log}: {label}, {res.distance_m:.1f} m over {tr.t[-1] - tr.t[0]:.1f} s, {len(tr)} points")
    print(f"  {repairs_line(walk.repairs)}")
    d = res.details
    print(f"  steps {d.get('steps')} ({d.get('steps_method')}), GPS fixes {d.get('gps_fixes')} "
          f"({d.get('gps_withheld')} withheld), gyro bias: {d.get('gyro_bias_source')}, initial heading "
          f"{d.get('initial_heading_deg'):.1f} deg ({d.get('initial_heading_source')})")
    if method != "thesis" and d.get("step_length"):
        print(f"  step length: {d['step_length']}, mean {float(np.mean(src.step_lengths_m)):.3f} m")
    if method == "thesis":
        print(f"  speed: {d.get('speed')}")
        if d.get("step_length_note"):
            print(f"  note: {d['step_length_note']}")
    if method == "ekf":
        print(f"  EKF: {d['gps_used']} GPS updates ({d['gps_rejected']} rejected), {d['compass_used']} compass "
              f"updates ({d['compass_rejected']} rejected), final gyro bias {d['final_gyro_bias_rad_s']:+.4f} rad/s, "
              f"step scale {d['final_step_scale']:.3f}")
        why = {"measured": "measured on this walk's kept fixes",
               "fallback": f"the default: fewer than {fusion.GPS_MODEL_MIN_FIXES} kept fixes to measure it on"}
        print(f"  GPS error correlation time: {d['gps_tau_s']:.0f} s, {why.get(d['gps_tau_source'], d['gps_tau_source'])}")
    if shown is not None and trimmed:
        print(f"  trimmed {shown.hidden_start_m:.0f} m / {shown.hidden_end_m:.0f} m: shown {int(shown.keep.sum())} "
              f"of {len(tr)} points")
    for n in d.get("notes", []) + d.get("thesis_notes", []):
        print(f"  note: {n}")
    for what in ("map", "geojson", "gpx"):
        if getattr(args, what):
            print(f"  wrote {getattr(args, what)}")
    return 0


def _jsonable(x):
    import numpy as np

    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    return x

"""The stages of :func:`walktraj.pipeline.process_log`, each calling the chapter's own code.

Each stage takes keyword arguments (walk, options, out, files, layers, gyro_cal, compass_cal, title),
writes its files into ``out``, records them in ``files`` and returns what goes in the summary. A
stage that does not apply to a walk (a stream is missing) raises ``_Skip`` with the reason, which is
reported; any other error fails the walk.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from .pipeline import _Skip, trim_track


def _sources(walk, gyro_cal, compass_cal, layers, method: str):
    """Chapter 5's prepared sources of the walk (steps, gyro, compasses, GPS), computed once.

    The thesis' step detector and compass are computed only for ``method == "thesis"``: the EKF and
    dead reckoning use neither, and the compass is one of the slowest stages on a long log.
    """
    from . import fusion

    if "_sources" not in layers:
        layers["_sources"] = fusion.prepare(walk, gyro_cal, compass_cal, thesis=method == "thesis")
    return layers["_sources"]


def stage_steps(*, walk, options, out: Path, files: dict, layers: dict, gyro_cal=None, compass_cal=None, **_) -> dict:
    """Steps (chapter 4): the thesis' detector for ``--method thesis``, the default one for ``ekf``.

    With a gyroscope the steps are the ones chapter 5's fusion uses (``fusion.prepare``), so the
    steps table and the track agree; ``--step-length`` then also sets the EKF's step lengths.
    """
    from . import steps

    src = _sources(walk, gyro_cal, compass_cal, layers, options.method) if walk.gyro is not None and len(walk.gyro) >= 2 else None
    if options.method == "thesis":
        result = getattr(src, "thesis_steps", None) or steps.detect_steps(walk, "thesis")
    else:
        result = src.steps if src is not None else steps.detect_steps(walk, "default")
    if not result.count:
        lengths, model = np.zeros(0), "no steps"
    else:
        sl = steps.resolve_step_lengths(walk, result, options.step_length)
        lengths, model = sl.lengths_m, sl.label
    if src is not None and result is src.steps:
        layers["_sources"] = replace(src, step_lengths_m=lengths)
    speed = steps.step_speed(result, lengths) if result.count else np.zeros(0)
    p = out / "steps.csv"
    # rounded first, then written by pandas' C float writer (a float_format formats each cell in Python)
    pd.DataFrame({"step": np.arange(1, result.count + 1), "t_s": result.times_s[:result.count],
                  "interval_s": result.intervals_s[:result.count], "length_m": lengths,
                  "speed_mps": speed}).round(3).to_csv(p, index=False)
    files["steps"] = str(p)
    layers["_steps"] = result
    return {"count": int(result.count), "method": result.method, "cadence_hz": float(result.cadence_hz),
            "walking_time_s": float(result.walking_time_s), "length_model": model,
            "mean_length_m": float(np.mean(lengths)) if len(lengths) else float("nan"),
            "distance_m": round(float(np.sum(lengths)), 3)}


def stage_track(*, walk, options, out: Path, files: dict, layers: dict, gyro_cal, compass_cal, title: str,
                **_) -> dict:
    """The track (chapter 5) with the chosen method, trimmed for privacy, exported as GeoJSON and GPX."""
    from . import export, fusion

    if walk.gyro is None or len(walk.gyro) < 2:
        raise _Skip("the log has no gyroscope, so no track can be dead-reckoned")
    src = _sources(walk, gyro_cal, compass_cal, layers, options.method)
    res = fusion.run_track(walk, method=options.method, sources=src)
    track = res.track
    label = track.label or options.method
    info = {"method": options.method, "label": label, "distance_m": round(float(res.distance_m), 3),
            "points": len(track), "trim_start_m": options.trim_start_m, "trim_end_m": options.trim_end_m,
            "details": res.details}
    if options.method == "thesis" and options.step_length != "auto":
        # The thesis' final run (fusion.THESIS_FINAL) takes its speed from GPS, or else from its
        # own steps at the program's fixed length: not from the lengths of steps.csv.
        info["step_length_note"] = (f"the thesis fusion runs on {res.details.get('speed')}: "
                                    "--step-length changes steps.csv only")
    layers["_track_enu"] = (label, track.east_m, track.north_m, (0.0, 0.0))
    info["georeferenced"] = res.lat is not None
    if res.lat is None:
        info["shown_points"] = 0
        layers["_track_info"] = info
        raise _Skip(f"the {options.method} track is not geo-referenced (the log has no GPS fix), "
                    "so it cannot go on a map or into GeoJSON/GPX", what="track map and exports")
    tr = trim_track(res.lat, res.lon, track.t, options.trim_start_m, options.trim_end_m)
    info["shown_points"] = int(tr.keep.sum())
    if (options.trim_start_m or options.trim_end_m) and not tr.keep.any():
        info["trim_note"] = (f"the trim ({options.trim_start_m:g} m + {options.trim_end_m:g} m) is at least the "
                             f"track's length ({tr.length_m:.0f} m): nothing of it is shown")
    layers[label] = (tr.lat, tr.lon, tr.t)
    # The figure shows what the map shows: the hidden stretches stay hidden there too, and with a
    # trim its axes are measured from the first point shown, not from the hidden start.
    e, n = np.asarray(track.east_m)[tr.keep], np.asarray(track.north_m)[tr.keep]
    origin = (float(e[0]), float(n[0])) if (options.trim_start_m or options.trim_end_m) and len(e) else (0.0, 0.0)
    layers["_track_enu"] = (label, e - origin[0], n - origin[1], origin)
    if walk.gps is not None and len(walk.gps):
        g = trim_track(walk.gps.lat, walk.gps.lon, walk.gps.t, options.trim_start_m, options.trim_end_m)
        layers["_gps"] = walk.gps.select(g.keep)
    geo = {k: v for k, v in layers.items() if not k.startswith("_")}
    if "_gps" in layers and len(layers["_gps"]):
        g = layers["_gps"]
        geo["GPS"] = (g.lat, g.lon, g.t)
    p = out / "track.geojson"
    info["geojson_points"] = export.write_geojson(p, geo, {"walk": options.walk_id or "", "method": options.method,
                                                         "trim_start_m": options.trim_start_m,
                                                         "trim_end_m": options.trim_end_m})
    files["geojson"] = str(p)
    p = out / "track.gpx"
    info["gpx_points"] = export.write_gpx(p, geo, start_utc=walk.meta.start_utc, name=title)
    files["gpx"] = str(p)
    return info


def stage_map(*, walk, options, out: Path, files: dict, layers: dict, title: str, **_) -> dict:
    """The walk's map (folium, standalone HTML): GPS fixes and the track, both trimmed."""
    from .maps import save_map, walk_map

    gps = layers.get("_gps")
    if gps is None and walk.gps is not None and len(walk.gps):
        g = trim_track(walk.gps.lat, walk.gps.lon, walk.gps.t, options.trim_start_m, options.trim_end_m)
        gps = walk.gps.select(g.keep)
    tracks = {k: (v[0], v[1]) for k, v in layers.items() if not k.startswith("_") and len(v[0])}
    if (gps is None or not len(gps)) and not tracks:
        if options.trim_start_m or options.trim_end_m:
            raise _Skip(f"the trim ({options.trim_start_m:g} m + {options.trim_end_m:g} m) hides every GPS fix "
                        "and track point: nothing to show")
        raise _Skip("no GPS fix and no geo-referenced track to put on a map")
    note = ""
    if options.trim_start_m or options.trim_end_m:
        note = f"first {options.trim_start_m:.0f} m and last {options.trim_end_m:.0f} m hidden"
    m = walk_map(title, gps=gps, tracks=tracks, note=note)
    p = out / "map.html"
    size = save_map(m, p)
    files["map"] = str(p)
    return {"layers": ["GPS"] * (gps is not None and len(gps) > 0) + list(tracks), "bytes": size}


def stage_figures(*, walk, options, out: Path, files: dict, layers: dict, title: str, **_) -> dict | None:
    """The chapter figures of this walk as PNG, drawn by the chapters' own plot helpers.

    Chapter 1: raw streams and sample intervals; chapter 3: the compass heading against the phone's
    own (or the field's disturbance flags when the phone logged no heading); chapter 4: the detection
    signal with the steps; chapter 5: the track and the GPS fixes on the walk's local plane, trimmed
    like the map.
    """
    if not options.figures:
        raise _Skip("--no-figures")
    from .plots import fusion as p_fusion
    from .plots import ingest as p_ingest
    from .plots import magnetometer as p_mag
    from .plots import steps as p_steps

    d = out / "figures"
    d.mkdir(exist_ok=True)
    written = []

    def save(fig, name):
        path = d / f"{name}.png"
        fig.savefig(path, dpi=100)
        written.append(str(path))
        _close(fig)

    save(p_ingest.raw_streams(walk, f"{title}: raw streams"), "01_raw_streams")
    save(p_ingest.interval_histogram(walk.accel.t, f"{title}: accelerometer sample intervals", what="sample"),
         "01_accel_intervals")
    src = layers.get("_sources")
    ch = getattr(src, "compass", None)
    if ch is not None:
        if walk.heading is not None and np.isfinite(walk.heading.true_deg).any():
            save(p_mag.heading_vs_phone({f"compass ({ch.calibration} calibration)": (ch.t, ch.true_deg)},
                                        walk.heading.t, walk.heading.true_deg,
                                        f"{title}: compass heading vs the phone's (true north)", "phone"),
                 "03_compass_vs_phone")
        else:
            save(p_mag.disturbance(ch, f"{title}: magnetic field"), "03_field")
    res = layers.get("_steps")
    if res is not None and res.count:
        save(p_steps.steps_figure(res, f"{title}: steps ({res.method} detector)"), "04_steps")
    tr = layers.get("_track_enu")
    if tr is not None and len(tr[1]):
        label, e, n, (e0, n0) = tr
        gps = layers.get("_gps")
        g_en = None
        if gps is not None and len(gps) and src is not None and src.plane:
            ge, gn = src.plane.to_enu(gps.lat, gps.lon)
            g_en = (ge - e0, gn - n0)  # on the same (re-originated) axes as the track
        trimmed = options.trim_start_m or options.trim_end_m
        what = "trimmed as on the map, origin at the first point shown" if trimmed else "track and GPS fixes"
        save(p_fusion.paths({label: (e, n)}, f"{title}: {label}, {what}", gps=g_en), "05_track")
    files["figures"] = written
    return {"count": len(written)}


def _close(fig) -> None:
    try:
        import matplotlib.pyplot as plt

        plt.close(fig)
    except Exception:  # an object-API Figure is not registered with pyplot; nothing to close
        pass

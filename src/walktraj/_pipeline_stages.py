"""The stages of :func:`walktraj.pipeline.process_log`, each calling the chapter's own code.

Each stage takes keyword arguments (walk, options, out, files, layers, gyro_cal, compass_cal, title),
writes its files into ``out``, records them in ``files`` and returns what goes in the summary. A
stage that does not apply to a walk (a stream is missing) raises ``_Skip`` with the reason, which is
reported; any other error fails the walk.
"""
from __future__ import annotations

import csv
from dataclasses import replace
from pathlib import Path

import numpy as np

from .pipeline import _Skip, trim_track


def stage_steps(*, walk, options, out: Path, files: dict, layers: dict, **_) -> dict:
    """Steps (chapter 4): the thesis' detector for ``--method thesis``, the default one otherwise."""
    from . import steps

    result = steps.detect_steps(walk, "thesis" if options.method == "thesis" else "default")
    if options.step_length == "auto":
        try:
            lengths, model = steps.step_lengths(walk, result, model="gps"), "weinberg, K fitted on this walk's GPS"
        except ValueError:  # no good GPS stretch to calibrate on
            lengths, model = steps.step_lengths(walk, result, model="weinberg"), "weinberg, default K"
    else:
        lengths, model = steps.step_lengths(walk, result, model="fixed", length_m=float(options.step_length)), "fixed"
    speed = steps.step_speed(result, lengths) if result.count else np.zeros(0)
    p = out / "steps.csv"
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["step", "t_s", "interval_s", "length_m", "speed_mps"])
        for i in range(result.count):
            w.writerow([i + 1, f"{result.times_s[i]:.3f}", f"{result.intervals_s[i]:.3f}",
                        f"{lengths[i]:.3f}", f"{speed[i]:.3f}"])
    files["steps"] = str(p)
    layers["_steps"] = (result, lengths)
    return {"count": int(result.count), "method": result.method, "cadence_hz": float(result.cadence_hz),
            "walking_time_s": float(result.walking_time_s), "length_model": model,
            "mean_length_m": float(np.mean(lengths)) if len(lengths) else float("nan"),
            "distance_m": float(np.sum(lengths))}


def _latlon(track):
    """(lat, lon) of a Track on its local plane; None when it is not geo-referenced."""
    from .geo import LocalPlane

    if getattr(track, "origin", None) is None:
        return None
    return LocalPlane(*track.origin).to_latlon(track.east_m, track.north_m)


def stage_track(*, walk, options, out: Path, files: dict, layers: dict, gyro_cal, compass_cal, **_) -> dict:
    """The track (chapter 5) with the chosen method, trimmed for privacy, exported as GeoJSON and GPX."""
    from . import export, fusion

    if walk.gyro is None:
        raise _Skip("the log has no gyroscope, so no track can be dead-reckoned")
    res = fusion.run_track(walk, method=options.method, gyro_calibration=gyro_cal, compass_calibration=compass_cal)
    track = res.track
    ll = _latlon(track)
    info = {"method": options.method, "label": track.label, "distance_m": track.distance_m,
            "points": len(track), "trim_start_m": options.trim_start_m, "trim_end_m": options.trim_end_m}
    label = track.label or options.method
    layers["_track_enu"] = (label, track.east_m, track.north_m)
    if ll is None:
        raise _Skip(f"the {options.method} track is not geo-referenced (the log has no GPS fix): no map or export")
    tr = trim_track(ll[0], ll[1], track.t, options.trim_start_m, options.trim_end_m)
    info["shown_points"] = int(tr.keep.sum())
    layers[label] = (tr.lat, tr.lon, tr.t)
    # The figure shows what the map shows: the hidden stretches stay hidden there too.
    layers["_track_enu"] = (label, np.asarray(track.east_m)[tr.keep], np.asarray(track.north_m)[tr.keep])
    if walk.gps is not None and len(walk.gps):
        g = trim_track(walk.gps.lat, walk.gps.lon, walk.gps.t, options.trim_start_m, options.trim_end_m)
        layers["_gps"] = _gps_subset(walk.gps, g.keep)
    geo = {k: v for k, v in layers.items() if not k.startswith("_")}
    p = out / "track.geojson"
    export.write_geojson(p, geo)
    files["geojson"] = str(p)
    p = out / "track.gpx"
    export.write_gpx(p, geo)
    files["gpx"] = str(p)
    return info


def _gps_subset(gps, keep: np.ndarray):
    """The GPS stream restricted to the fixes ``keep`` selects (every per-fix array masked)."""
    kw = {k: v[keep] for k, v in vars(gps).items() if isinstance(v, np.ndarray) and len(v) == len(keep)}
    return replace(gps, **kw)


def stage_map(*, walk, options, out: Path, files: dict, layers: dict, title: str, **_) -> dict:
    """The walk's map (folium, standalone HTML): GPS fixes and the track, both trimmed."""
    from .maps import save_map, walk_map

    gps = layers.get("_gps")
    if gps is None and walk.gps is not None and len(walk.gps):
        g = trim_track(walk.gps.lat, walk.gps.lon, walk.gps.t, options.trim_start_m, options.trim_end_m)
        gps = _gps_subset(walk.gps, g.keep)
    tracks = {k: (v[0], v[1]) for k, v in layers.items() if not k.startswith("_")}
    if (gps is None or not len(gps)) and not tracks:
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
    """The chapter figures of this walk as PNG, drawn by the chapters' own plot helpers."""
    if not options.figures:
        raise _Skip("--no-figures")
    from .plots import ingest as p_ingest
    from .plots.overview import track_figure

    d = out / "figures"
    d.mkdir(exist_ok=True)
    written = []

    def save(fig, name):
        path = d / f"{name}.png"
        fig.savefig(path, dpi=100)
        written.append(str(path))
        _close(fig)

    save(p_ingest.raw_streams(walk, f"{title}: raw streams"), "01_raw_streams")
    save(p_ingest.interval_histogram(walk.accel.t, f"{title}: accelerometer sample intervals"), "01_intervals")
    tr = layers.get("_track_enu")
    if tr is not None:
        save(track_figure({tr[0]: (tr[1], tr[2])}, title=f"{title}: {tr[0]} track ({options.method}), local east/north"),
             "05_track")
    files["figures"] = written
    return {"count": len(written)}


def _close(fig) -> None:
    try:
        import matplotlib.pyplot as plt

        plt.close(fig)
    except Exception:  # an object-API Figure is not registered with pyplot; nothing to close
        pass

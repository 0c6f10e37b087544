"""Tracks to files: GeoJSON (RFC 7946) and GPX 1.1.

Layers are ``{label: (lat, lon)}`` or ``{label: (lat, lon, t_s)}`` (degrees, degrees, seconds from
the walk's first sample). Non-finite points are dropped and counted (returned), never silently.
GeoJSON: one LineString Feature per layer, coordinates ``[lon, lat]`` rounded to 1e-7 degrees
(about 1 cm), times in the ``t_s`` property. GPX: one track per layer; with ``start_utc`` each point
gets its absolute time, otherwise no time (GPX times are absolute). The GPX file is written as one
string built from whole arrays (:func:`gpx_xml`), not through gpxpy's one object per point (16k
points: 0.5 s); :func:`to_gpx` still gives a gpxpy object and :func:`read_gpx` reads with gpxpy.
"""
from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import escape

import numpy as np

#: Coordinate decimals written (1e-7 degrees, about 1 cm).
DECIMALS = 7


def _layer(v, label=""):
    lat = np.asarray(v[0], dtype=float)
    lon = np.asarray(v[1], dtype=float)
    t = np.asarray(v[2], dtype=float) if len(v) > 2 and v[2] is not None else None
    ok = np.isfinite(lat) & np.isfinite(lon)
    if t is not None:
        ok &= np.isfinite(t)
    # GPX requires |lat| <= 90 and |lon| <= 180, and a GeoJSON reader would draw such a point
    # anywhere: a track off the earth is a bug upstream, not something to write.
    off = ok & ((np.abs(lat) > 90) | (np.abs(lon) > 180))
    if off.any():
        i = int(np.flatnonzero(off)[0])
        raise ValueError(f"layer {str(label)!r}: {int(off.sum())} point(s) off the earth, the first "
                         f"(point {i}) at latitude {lat[i]:g}, longitude {lon[i]:g}")
    return lat[ok], lon[ok], (t[ok] if t is not None else None), int((~ok).sum())


def to_geojson(layers: Mapping[str, tuple], properties: Mapping | None = None) -> dict:
    """A GeoJSON FeatureCollection, one LineString per layer.

    Parameters
    ----------
    layers : mapping of str to (lat, lon) or (lat, lon, t_s)
        Degrees, degrees, seconds.
    properties : mapping, optional
        Extra properties copied onto every feature (e.g. walk id, method).

    Returns
    -------
    dict
        Each feature's properties: ``label``, ``points``, ``dropped`` (non-finite points left out),
        and ``t_s`` (list) when times were given. Geometry: a LineString, a Point for one point,
        null for none.

    Raises
    ------
    ValueError
        When a point has ``|lat| > 90`` or ``|lon| > 180``.
    """
    feats = []
    for label, v in layers.items():
        lat, lon, t, dropped = _layer(v, label)
        props = dict(properties or {})
        props.update(label=str(label), points=int(len(lat)), dropped=dropped)
        if t is not None:
            props["t_s"] = [round(float(x), 3) for x in t]
        coords = np.round(np.column_stack([lon, lat]), DECIMALS).tolist()
        # A LineString needs two positions (RFC 7946, 3.1.4); a layer with none (all trimmed away)
        # is a feature without geometry (3.2 allows null), so its label and counts stay.
        geom = {"type": "LineString", "coordinates": coords} if len(coords) >= 2 else \
            {"type": "Point", "coordinates": coords[0]} if coords else None
        feats.append({"type": "Feature", "properties": props, "geometry": geom})
    return {"type": "FeatureCollection", "features": feats}


def write_geojson(path, layers: Mapping[str, tuple], properties: Mapping | None = None) -> int:
    """Write :func:`to_geojson` to ``path`` (UTF-8); returns the number of points written."""
    doc = to_geojson(layers, properties)
    Path(path).write_text(json.dumps(doc, ensure_ascii=False), encoding="utf-8")
    return sum(f["properties"]["points"] for f in doc["features"])


def read_geojson(path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """Layers back from a file written by :func:`write_geojson`: ``{label: (lat, lon, t_s or None)}``."""
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    out = {}
    for f in doc["features"]:
        geom = f.get("geometry") or {"coordinates": []}
        c = np.asarray(geom["coordinates"], dtype=float).reshape(-1, 2)
        t = f["properties"].get("t_s")
        out[f["properties"]["label"]] = (c[:, 1], c[:, 0], None if t is None else np.asarray(t, dtype=float))
    return out


def to_gpx(layers: Mapping[str, tuple], start_utc: datetime | None = None, name: str = ""):
    """A ``gpxpy.gpx.GPX`` with one track (one segment) per layer.

    Parameters
    ----------
    layers : mapping of str to (lat, lon) or (lat, lon, t_s)
    start_utc : datetime, optional
        Absolute time of t = 0; points get ``start_utc + t_s`` when both are known.
    name : str
        The GPX's name.
    """
    import gpxpy.gpx

    g = gpxpy.gpx.GPX()
    g.name = name or None
    g.creator = "walktraj"
    if start_utc is not None and start_utc.tzinfo is None:
        start_utc = start_utc.replace(tzinfo=timezone.utc)
    for label, v in layers.items():
        lat, lon, t, _ = _layer(v, label)
        trk = gpxpy.gpx.GPXTrack(name=str(label))
        seg = gpxpy.gpx.GPXTrackSegment()
        for i in range(len(lat)):  # gpxpy is object-per-point; export runs once per walk
            when = start_utc + timedelta(seconds=float(t[i])) if (t is not None and start_utc is not None) else None
            seg.points.append(gpxpy.gpx.GPXTrackPoint(round(float(lat[i]), DECIMALS), round(float(lon[i]), DECIMALS),
                                                      time=when))
        trk.segments.append(seg)
        g.tracks.append(trk)
    return g


_GPX_HEAD = ('<?xml version="1.0" encoding="UTF-8"?>\n'
             '<gpx xmlns="http://www.topografix.com/GPX/1/1" '
             'xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
             'xsi:schemaLocation="http://www.topografix.com/GPX/1/1 http://www.topografix.com/GPX/1/1/gpx.xsd" '
             'version="1.1" creator="walktraj">\n')


def _utc_naive(when: datetime) -> datetime:
    """``when`` in UTC without tzinfo (a naive datetime is taken as UTC already)."""
    return when if when.tzinfo is None else when.astimezone(timezone.utc).replace(tzinfo=None)


def gpx_xml(layers: Mapping[str, tuple], start_utc: datetime | None = None, name: str = "") -> tuple[str, int]:
    """GPX 1.1 XML with one track (one segment) per layer, and the number of points in it.

    The same document :func:`to_gpx` describes, built as one string: each layer's points are
    formatted by a single ``%`` over a repeated template, and the times by numpy's
    ``datetime64`` (microseconds, UTC, ``Z``), so the cost is C loops over arrays.

    Parameters
    ----------
    layers : mapping of str to (lat, lon) or (lat, lon, t_s)
        Degrees, degrees, seconds from t = 0.
    start_utc : datetime, optional
        Absolute time of t = 0 (naive = UTC); points get times only when it and ``t_s`` are known.
    name : str
        The GPX's name (XML-escaped, as the track names).

    Returns
    -------
    xml : str
    points : int
    """
    parts, total = [_GPX_HEAD], 0
    if name:
        parts.append(f"  <metadata>\n    <name>{escape(str(name))}</name>\n  </metadata>\n")
    t0 = None if start_utc is None else np.datetime64(_utc_naive(start_utc), "us")
    for label, v in layers.items():
        lat, lon, t, _ = _layer(v, label)
        n = len(lat)
        total += n
        parts.append(f"  <trk>\n    <name>{escape(str(label))}</name>\n    <trkseg>\n")
        if n:
            ll = np.column_stack([np.round(lat, DECIMALS), np.round(lon, DECIMALS)])
            if t is not None and t0 is not None:
                when = t0 + np.round(t * 1e6).astype(np.int64).astype("timedelta64[us]")
                iso = np.datetime_as_string(when, unit="us")
                vals = [x for row in zip(ll[:, 0].tolist(), ll[:, 1].tolist(), iso.tolist()) for x in row]
                tpl = '      <trkpt lat="%.7f" lon="%.7f">\n        <time>%sZ</time>\n      </trkpt>\n'
            else:
                vals = ll.ravel().tolist()
                tpl = '      <trkpt lat="%.7f" lon="%.7f"></trkpt>\n'
            parts.append((tpl * n) % tuple(vals))
        parts.append("    </trkseg>\n  </trk>\n")
    parts.append("</gpx>\n")
    return "".join(parts), total


def write_gpx(path, layers: Mapping[str, tuple], start_utc: datetime | None = None, name: str = "") -> int:
    """Write :func:`gpx_xml` (GPX 1.1) to ``path`` (UTF-8); returns the number of points written."""
    xml, n = gpx_xml(layers, start_utc, name)
    Path(path).write_text(xml, encoding="utf-8")
    return n


def read_gpx(path) -> dict[str, tuple[np.ndarray, np.ndarray, list]]:
    """Layers back from a GPX file: ``{track name: (lat, lon, times)}`` (times: datetimes or None)."""
    import gpxpy

    with open(path, encoding="utf-8") as f:
        g = gpxpy.parse(f)
    out = {}
    for tr in g.tracks:
        pts = [p for s in tr.segments for p in s.points]
        out[tr.name] = (np.array([p.latitude for p in pts]), np.array([p.longitude for p in pts]),
                        [p.time for p in pts])
    return out

"""Folium maps of walks: GPS fixes with their accuracy, and any number of estimated tracks.

Every map has toggleable layers (``folium.FeatureGroup`` + ``LayerControl``), start and end
markers, a legend, a scale bar, and is fitted to the walk's bounds. Tracks are simplified with
Ramer-Douglas-Peucker (:func:`walktraj.geo.simplify_rdp`, tolerance ``simplify_m`` metres) so that
long walks stay light.

Every user-provided string (walk title, track label, file name) goes through :func:`safe_text`
before it reaches the page: folium puts tooltips inside JavaScript template literals and Leaflet
puts layer names into ``innerHTML``, so HTML escaping alone is not enough (a ``${...}`` or a
backtick would still run); :func:`safe_text` escapes those too.
"""
from __future__ import annotations

import html
import json
from typing import Mapping

import folium
import numpy as np
from branca.element import MacroElement
from folium.template import Template

from .geo import LocalPlane, simplify_rdp

#: Default tolerance (m) of the track simplification: well below GPS error, invisible at street zoom.
SIMPLIFY_M = 0.5

#: Colours of the usual layers; other labels take the next colour of ``_CYCLE``.
COLOURS = {
    "GPS": "#555555",
    "gyro dead reckoning": "#1f3fbf",
    "dead reckoning": "#1f3fbf",
    "PDR": "#1f3fbf",
    "thesis fusion": "#d62728",
    "EKF": "#2ca02c",
    "truth": "#000000",
}
_CYCLE = ["#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"]


def safe_text(text) -> str:
    """``text`` escaped for HTML and for JavaScript template literals (backtick, ``$``, backslash)."""
    s = html.escape(str(text), quote=True)
    return s.replace("`", "&#96;").replace("$", "&#36;").replace("\\", "&#92;")


def _colour(label: str, used: dict) -> str:
    if label in COLOURS:
        return COLOURS[label]
    if label not in used:
        used[label] = _CYCLE[len(used) % len(_CYCLE)]
    return used[label]


def _finite(lat, lon):
    lat = np.asarray(lat, dtype=float)
    lon = np.asarray(lon, dtype=float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    return lat[ok], lon[ok]


def simplify_latlon(lat, lon, tolerance_m: float = SIMPLIFY_M):
    """A track (degrees) simplified by Ramer-Douglas-Peucker with ``tolerance_m`` metres.

    NaN points are dropped. Returns ``(lat, lon)`` arrays (degrees).
    """
    lat, lon = _finite(lat, lon)
    if len(lat) <= 2 or tolerance_m <= 0:
        return lat, lon
    plane = LocalPlane(float(lat[0]), float(lon[0]))
    e, n = plane.to_enu(lat, lon)
    k = simplify_rdp(e, n, tolerance_m)
    return lat[k], lon[k]


def _legend(title: str, entries: list[tuple[str, str]], note: str = "") -> folium.Element:
    rows = "".join(
        f'<div><span style="display:inline-block;width:14px;height:4px;background:{c};'
        f'margin-right:6px;vertical-align:middle"></span>{safe_text(lab)}</div>' for lab, c in entries)
    extra = f'<div style="color:#555;margin-top:3px">{safe_text(note)}</div>' if note else ""
    return folium.Element(
        '<div class="walktraj-legend" style="position:fixed;bottom:30px;right:10px;z-index:9999;'
        'background:white;padding:6px 8px;border:1px solid #999;border-radius:4px;font:12px sans-serif;'
        f'max-width:300px"><b>{safe_text(title)}</b>{rows}{extra}</div>')


def walk_map(title: str, gps=None, tracks: Mapping[str, tuple] | None = None, *,
             simplify_m: float = SIMPLIFY_M, accuracy_circles: bool = True,
             tiles: str = "OpenStreetMap", note: str = "") -> folium.Map:
    """A map of one walk: GPS fixes (with accuracy circles) and estimated tracks, as layers.

    Parameters
    ----------
    title : str
        Shown in the legend (escaped; any string is safe).
    gps : walktraj.walk.GPS or None
        The walk's fixes (``lat``, ``lon`` degrees, ``h_acc_m`` metres, ``t`` s). Each fix is a small
        dot with a tooltip; its reported horizontal accuracy is a circle of that radius (m).
    tracks : mapping of str to (lat, lon), optional
        Tracks to draw, label -> (latitude, longitude) arrays in degrees; NaN points are skipped.
        Each is simplified with ``simplify_m`` metres tolerance.
    simplify_m : float
        Ramer-Douglas-Peucker tolerance (m) for tracks and the GPS line; 0 keeps every point.
    accuracy_circles : bool
        Draw the GPS accuracy circles.
    tiles : str
        Folium tile layer name.
    note : str
        An extra line under the legend (escaped).

    Returns
    -------
    folium.Map
        Raises ValueError when neither GPS nor any track has a finite point (no map is possible).
    """
    tracks = dict(tracks or {})
    all_lat, all_lon = [], []
    if gps is not None and len(gps):
        glat, glon = _finite(gps.lat, gps.lon)
        all_lat.append(glat)
        all_lon.append(glon)
    for lat, lon in tracks.values():
        a, b = _finite(lat, lon)
        all_lat.append(a)
        all_lon.append(b)
    lat_all = np.concatenate(all_lat) if all_lat else np.array([])
    lon_all = np.concatenate(all_lon) if all_lon else np.array([])
    if not len(lat_all):
        raise ValueError(f"no finite GPS fix or track point: no map is possible for {title!r}")

    m = folium.Map(location=[float(np.mean(lat_all)), float(np.mean(lon_all))], zoom_start=17,
                   tiles=tiles, control_scale=True)
    legend: list[tuple[str, str]] = []
    used: dict = {}

    if gps is not None and len(gps):
        _add_gps(m, gps, simplify_m, accuracy_circles)
        legend.append(("GPS fixes (circles: reported accuracy)" if accuracy_circles else "GPS fixes",
                       COLOURS["GPS"]))

    for label, (lat, lon) in tracks.items():
        slat, slon = simplify_latlon(lat, lon, simplify_m)
        if not len(slat):
            continue
        col = _colour(label, used)
        fg = folium.FeatureGroup(name=safe_text(label), show=True)
        folium.PolyLine(np.round(np.c_[slat, slon], 7).tolist(), color=col, weight=3, opacity=0.85,
                        tooltip=folium.Tooltip(safe_text(label))).add_to(fg)
        fg.add_to(m)
        legend.append((label, col))

    # Start and end of the walk: of the GPS when there is one, else of the first track.
    if gps is not None and len(gps) and len(all_lat[0]):
        s_lat, s_lon = all_lat[0], all_lon[0]
    else:
        s_lat, s_lon = lat_all, lon_all
    marks = folium.FeatureGroup(name="start / end", show=True)
    folium.Marker([float(s_lat[0]), float(s_lon[0])], tooltip=folium.Tooltip(safe_text(f"start: {title}")),
                  icon=folium.Icon(color="green", icon="play")).add_to(marks)
    folium.Marker([float(s_lat[-1]), float(s_lon[-1])], tooltip=folium.Tooltip(safe_text(f"end: {title}")),
                  icon=folium.Icon(color="red", icon="stop")).add_to(marks)
    marks.add_to(m)

    folium.LayerControl(collapsed=False).add_to(m)
    m.get_root().html.add_child(_legend(title, legend, note))
    m.fit_bounds([[float(lat_all.min()), float(lon_all.min())], [float(lat_all.max()), float(lon_all.max())]])
    return m


class _Fixes(MacroElement):
    """Every GPS fix as a dot with a tooltip and (optionally) its accuracy circle, from one compact
    array ``[[lat, lon, acc_m or null, t_s], ...]`` looped over in JavaScript.

    One folium object per fix would cost about 0.5 kB each and a GeoJSON feature about 0.15 kB; this
    costs about 35 bytes, so an hour of 1 Hz fixes stays near 0.1 MB. The array holds numbers only
    (``json.dumps`` of floats), so nothing user-provided reaches the script.
    """

    _template = Template("""
{% macro script(this, kwargs) %}
(function () {
  var fixes = {{ this.data }};
  var layer = {{ this._parent.get_name() }};
  for (var i = 0; i < fixes.length; i++) {
    var f = fixes[i];
    {%- if this.circles %}
    if (f[2] !== null) {
      L.circle([f[0], f[1]], {radius: f[2], color: {{ this.color }}, weight: 0.5, opacity: 0.3,
                              fillOpacity: 0.04, interactive: false}).addTo(layer);
    }
    {%- endif %}
    L.circleMarker([f[0], f[1]], {radius: 2, color: {{ this.color }}, weight: 1, fillOpacity: 0.9})
      .bindTooltip("t " + f[3] + " s" + (f[2] === null ? "" : ", accuracy " + f[2] + " m"))
      .addTo(layer);
  }
})();
{% endmacro %}
""")

    def __init__(self, lat, lon, acc, t, circles: bool, color: str):
        super().__init__()
        self._name = "WalktrajFixes"
        rows = [[round(float(a), 6), round(float(b), 6), (round(float(c), 1) if np.isfinite(c) else None),
                 round(float(d), 1)] for a, b, c, d in zip(lat, lon, acc, t)]
        self.data = json.dumps(rows, separators=(",", ":"))
        self.circles = bool(circles)
        self.color = json.dumps(color)


def _add_gps(m: folium.Map, gps, simplify_m: float, accuracy_circles: bool) -> None:
    """GPS layer: a simplified line through the fixes, a dot per fix, an accuracy circle per fix."""
    lat = np.asarray(gps.lat, dtype=float)
    lon = np.asarray(gps.lon, dtype=float)
    t = np.asarray(gps.t, dtype=float)
    acc = np.asarray(getattr(gps, "h_acc_m", np.full(len(lat), np.nan)), dtype=float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    lat, lon, t, acc = lat[ok], lon[ok], t[ok], acc[ok]
    fg = folium.FeatureGroup(name="GPS fixes", show=True)
    slat, slon = simplify_latlon(lat, lon, simplify_m)
    if len(slat) >= 2:
        folium.PolyLine(np.round(np.c_[slat, slon], 7).tolist(), color=COLOURS["GPS"], weight=2,
                        opacity=0.6, dash_array="4 4").add_to(fg)
    _Fixes(lat, lon, acc, t, accuracy_circles and bool(np.isfinite(acc).any()), COLOURS["GPS"]).add_to(fg)
    fg.add_to(m)


def gps_map(gps, title: str) -> folium.Map:
    """A map of raw GPS fixes with their accuracy circles (no estimated tracks).

    Parameters
    ----------
    gps : walktraj.walk.GPS
        Fixes: ``lat``, ``lon`` (degrees), ``h_acc_m`` (m), ``t`` (s).
    title : str
        Legend title (escaped).

    Returns
    -------
    folium.Map
        Raises ValueError when the stream has no finite fix.
    """
    if gps is None or not len(gps):
        raise ValueError(f"no GPS fixes: no map is possible for {title!r}")
    return walk_map(title, gps=gps, simplify_m=0.0)


def save_map(m: folium.Map, path) -> int:
    """Write ``m`` as a standalone HTML file; returns its size in bytes."""
    m.save(str(path))
    from pathlib import Path
    return Path(path).stat().st_size

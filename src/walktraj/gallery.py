"""The book's gallery: one thumbnail per walk, linking to that walk's map further down the page.

Built when the book is built (``book/gallery.md`` calls :func:`gallery_html` and :func:`walk_map_html`):
each thumbnail is a small matplotlib PNG of the walk's track, embedded in the page. Every string
that comes from the manifest or a log (a user's own walk title) is escaped with
:func:`walktraj.maps.safe_text` before it reaches the HTML.
"""
from __future__ import annotations

import base64
import json
from dataclasses import dataclass, field

import numpy as np

from .maps import safe_text


@dataclass
class WalkView:
    """What the gallery shows of one walk.

    Attributes
    ----------
    walk_id, title : str
    thumbnail_png : bytes
        PNG of the tracks (local east/north metres).
    tracks_latlon : dict of str to (lat, lon)
        Geo-referenced tracks for the map (degrees).
    gps : GPS stream or None
    note : str
        Why something is missing (no GPS, no gyroscope).
    """

    walk_id: str
    title: str
    thumbnail_png: bytes = b""
    tracks_latlon: dict = field(default_factory=dict)
    gps: object = None
    note: str = ""

    @property
    def has_map(self) -> bool:
        return bool(self.tracks_latlon) or (self.gps is not None and len(self.gps) > 0)


def walk_view(walk_id: str, method: str = "ekf") -> WalkView:
    """Track (with :func:`walktraj.fusion.run_track`), thumbnail and map layers of one manifest walk."""
    from . import datasets, fusion
    from .geo import LocalPlane
    from .plots.overview import text_thumbnail_png, thumbnail_png

    e = datasets.entry(walk_id)
    walk = datasets.load(walk_id)
    v = WalkView(walk_id, e.title)
    enu: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    gps = walk.gps if walk.gps is not None and len(walk.gps) else None
    plane = None
    if gps is not None and np.isfinite(gps.lat).any():
        plane = LocalPlane.at_first_valid(gps.lat, gps.lon)
        enu["GPS"] = plane.to_enu(gps.lat, gps.lon)
        v.gps = gps
    notes = []
    if walk.gyro is None:
        notes.append("accelerometer only: no gyroscope, so no track")
    else:
        res = fusion.run_track(walk, method=method)
        tr = res.track
        label = tr.label or method
        if tr.origin is not None:
            lat, lon = LocalPlane(*tr.origin).to_latlon(tr.east_m, tr.north_m)
            v.tracks_latlon[label] = (lat, lon)
            enu[label] = (plane or LocalPlane(*tr.origin)).to_enu(lat, lon)
        else:
            enu[label] = (tr.east_m, tr.north_m)
            notes.append("no GPS fix, so the track is in metres from the start and has no map")
    if gps is None and walk.gyro is not None and not notes:
        notes.append("no GPS fix")
    v.note = "; ".join(notes)
    if enu and max(_extent_m(*xy) for xy in enu.values()) >= MIN_EXTENT_M:
        v.thumbnail_png = thumbnail_png(enu)
    else:
        v.thumbnail_png = text_thumbnail_png(f"the track stays within {MIN_EXTENT_M:.0f} m of its start" if enu
                                             else v.note)
    return v


#: A track smaller than this (m) across is drawn as text: a dot says nothing.
MIN_EXTENT_M = 1.0


def _extent_m(e, n) -> float:
    e = np.asarray(e, dtype=float)
    n = np.asarray(n, dtype=float)
    ok = np.isfinite(e) & np.isfinite(n)
    if not ok.any():
        return 0.0
    return float(max(np.ptp(e[ok]), np.ptp(n[ok])))


def anchor(walk_id: str) -> str:
    """HTML id of a walk's map section (walk ids are already safe: ``[a-z0-9-]``)."""
    return f"map-{walk_id}"


def gallery_html(views: list[WalkView]) -> str:
    """The thumbnail grid: one linked figure per walk."""
    cells = []
    for v in views:
        img = (f'<img src="data:image/png;base64,{base64.b64encode(v.thumbnail_png).decode()}" '
               f'alt="{safe_text("track of " + v.title)}" width="160" height="160">' if v.thumbnail_png
               else '<div style="width:160px;height:160px;background:#eee"></div>')
        target = f"#{anchor(v.walk_id)}"
        cells.append(
            '<figure class="walktraj-thumb" style="display:inline-block;width:180px;margin:6px;'
            f'vertical-align:top;text-align:center"><a href="{target}">{img}</a>'
            f'<figcaption style="font-size:0.8em"><a href="{target}">{safe_text(v.walk_id)}</a><br>'
            f'{safe_text(v.title)}</figcaption></figure>')
    return '<div class="walktraj-gallery">' + "".join(cells) + "</div>"


def walk_map_html(v: WalkView) -> str:
    """A walk's section: anchor, title, and its folium map (or why there is none).

    The wrapper carries ``data-polylines`` (how many lines the map must draw: one per track plus
    the GPS line) and ``data-layers`` (the overlay names), which the browser test checks.
    """
    from .maps import walk_map

    head = f'<h3 style="font-size:1.1em">{safe_text(v.walk_id)}: {safe_text(v.title)}</h3>'
    if not v.has_map:
        return (f'<div class="walktraj-nomap" id="{anchor(v.walk_id)}">{head}'
                f'<p>No map: {safe_text(v.note or "no position")}.</p></div>')
    m = walk_map(v.title, gps=v.gps, tracks=v.tracks_latlon)
    n_gps_line = int(v.gps is not None and np.isfinite(np.asarray(v.gps.lat, dtype=float)).sum() >= 2)
    layers = (["GPS fixes"] if v.gps is not None else []) + list(v.tracks_latlon) + ["start / end"]
    note = f"<p>{safe_text(v.note)}.</p>" if v.note else ""
    return (f'<div class="walktraj-map" id="{anchor(v.walk_id)}" data-walk="{safe_text(v.walk_id)}" '
            f'data-polylines="{len(v.tracks_latlon) + n_gps_line}" '
            f'data-layers="{safe_text(json.dumps(layers))}">{head}{note}{m._repr_html_()}</div>')

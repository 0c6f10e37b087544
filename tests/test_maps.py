"""Maps: layers, markers, legend, escaping of user strings, size of a long walk's map."""
import numpy as np
import pytest

from walktraj import maps
from walktraj.geo import LocalPlane
from walktraj.walk import GPS

HOSTILE = 'walk <script>alert("x")</script> ${alert(1)} `tick` \\ & "quote"'


def _gps(n=600, seed=0, lat0=-33.889, lon0=151.193):
    """n fixes at 1 Hz along a 1.4 m/s square-ish loop, accuracy 5 m."""
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    ang = 2 * np.pi * t / n
    e, nn = 60 * np.cos(ang) + rng.normal(0, 2, n), 60 * np.sin(ang) + rng.normal(0, 2, n)
    lat, lon = LocalPlane(lat0, lon0).to_latlon(e, nn)
    f = np.full(n, np.nan)
    return GPS(t=t, lat=lat, lon=lon, alt_m=f, speed_mps=f, course_deg=f, h_acc_m=np.full(n, 5.0), v_acc_m=f)


def _html(m):
    return m.get_root().render()


def test_gps_map_has_scale_layers_and_markers():
    s = _html(maps.gps_map(_gps(), "a walk"))
    assert '"controlScale": true' in s or "control_scale" in s or "L.control.scale" in s
    assert "L.control.layers" in s
    assert s.count("L.marker(") == 2  # start and end
    assert "walktraj-legend" in s
    assert "fitBounds" in s


def test_every_fix_gets_an_accuracy_circle():
    g = _gps(n=123)
    s = _html(maps.gps_map(g, "w"))
    assert s.count('"acc_m": 5.0') == 2 * 123  # once in the dots layer, once in the circles layer
    assert "new L.circle(latlng" in s


def test_hostile_title_and_labels_are_escaped():
    g = _gps()
    m = maps.walk_map(HOSTILE, gps=g, tracks={HOSTILE: (g.lat, g.lon)})
    s = _html(m)
    assert "<script>alert" not in s
    assert "${alert" not in s
    assert "`tick`" not in s
    assert "&lt;script&gt;alert" in s  # it is shown, as text


def test_safe_text_escapes_template_literal_breakers():
    out = maps.safe_text("a`b${c}\\d<e>&")
    for bad in "`$\\<>":
        assert bad not in out


def test_one_hour_walk_map_stays_under_1_5_mb(tmp_path):
    n = 3600
    g = _gps(n=n, seed=1)
    rng = np.random.default_rng(2)
    # three dense estimated tracks at 50 Hz (180000 points each), as a fusion would give
    tt = np.linspace(0, n - 1, 50 * n)
    tracks = {}
    for k, lab in enumerate(["gyro dead reckoning", "thesis fusion", "EKF"]):
        lat = np.interp(tt, g.t, g.lat) + rng.normal(0, 1e-7, len(tt))
        lon = np.interp(tt, g.t, g.lon) + rng.normal(0, 1e-7, len(tt))
        tracks[lab] = (lat, lon)
    size = maps.save_map(maps.walk_map("hour", gps=g, tracks=tracks), tmp_path / "m.html")
    assert size < 1.5e6


def test_simplified_track_stays_within_tolerance():
    g = _gps(n=2000, seed=3)
    slat, slon = maps.simplify_latlon(g.lat, g.lon, 1.0)
    assert len(slat) < len(g.lat)
    p = LocalPlane(float(g.lat[0]), float(g.lon[0]))
    e, n = p.to_enu(g.lat, g.lon)
    se, sn = p.to_enu(slat, slon)
    # distance of every original point to the simplified polyline
    a = np.c_[se[:-1], sn[:-1]]
    b = np.c_[se[1:], sn[1:]]
    pts = np.c_[e, n]
    ab = b - a
    tproj = np.clip(((pts[:, None, :] - a[None]) * ab[None]).sum(-1) / (ab ** 2).sum(-1).clip(1e-12), 0, 1)
    d = np.linalg.norm(pts[:, None, :] - (a[None] + tproj[..., None] * ab[None]), axis=-1).min(axis=1)
    assert d.max() <= 1.0 + 1e-6


def test_no_points_no_map():
    with pytest.raises(ValueError, match="no map"):
        maps.walk_map("empty", gps=None, tracks={"x": (np.array([np.nan]), np.array([np.nan]))})

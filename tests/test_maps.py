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


def _fixes(s):
    import json
    import re

    return json.loads(re.search(r"var fixes = (\[.*?\]\]);", s, re.S).group(1))


def test_every_fix_gets_a_dot_and_an_accuracy_circle():
    g = _gps(n=123)
    s = _html(maps.gps_map(g, "w"))
    f = np.array(_fixes(s), dtype=float)
    assert f.shape == (123, 4)
    assert np.allclose(f[:, 0], g.lat, atol=1e-6) and np.allclose(f[:, 1], g.lon, atol=1e-6)
    assert np.allclose(f[:, 2], 5.0) and np.allclose(f[:, 3], g.t)
    assert "L.circle([f[0], f[1]], {radius: f[2]" in s and "L.circleMarker(" in s


def test_fixes_without_accuracy_get_no_circle():
    g = _gps(n=10)
    g.h_acc_m[:] = np.nan
    s = _html(maps.gps_map(g, "w"))
    assert all(row[2] is None for row in _fixes(s))
    assert "L.circle([" not in s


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


_HARNESS = r"""
globalThis.__pwned = 0;
const seen = [];
const handler = {
  get(t, p) { if (p === Symbol.toPrimitive) return () => ""; if (p === "then") return undefined; return P; },
  apply(t, self, args) { for (const a of args) if (typeof a === "string") seen.push(a); return P; },
  construct(t, args) { for (const a of args) if (typeof a === "string") seen.push(a); return P; },
};
const P = new Proxy(function () {}, handler);
globalThis.L = P; globalThis.document = P; globalThis.window = globalThis;
const scripts = JSON.parse(require("fs").readFileSync(process.argv[2], "utf8"));
for (const s of scripts) { (0, eval)(s); }
console.log(JSON.stringify({pwned: globalThis.__pwned, seen}));
"""

PAYLOADS = ("${globalThis.__pwned = 1}", "`+(globalThis.__pwned = 2)+`", "</script><script>globalThis.__pwned = 3</script>",
            "\"; globalThis.__pwned = 4; \"", "'; globalThis.__pwned = 5; '", "\\`${globalThis.__pwned = 6}",
            "<img src=x onerror=\"globalThis.__pwned = 7\">")


def test_hostile_title_does_not_execute_when_the_map_script_runs(tmp_path):
    """Run every inline script of the page in node (Leaflet stubbed by a Proxy that accepts any call):
    the payloads in the title and track label must stay text."""
    import json
    import re
    import subprocess

    title = " ".join(PAYLOADS)
    g = _gps(n=20)
    s = _html(maps.walk_map(title, gps=g, tracks={title: (g.lat, g.lon)}, note=title))
    scripts = [b for a, b in re.findall(r"<script( [^>]*)?>(.*?)</script>", s, re.S) if "src=" not in (a or "")]
    assert len(scripts) >= 1
    (tmp_path / "s.json").write_text(json.dumps(scripts))
    (tmp_path / "h.js").write_text(_HARNESS)
    out = subprocess.run(["node", str(tmp_path / "h.js"), str(tmp_path / "s.json")], capture_output=True, text=True,
                         timeout=60, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["pwned"] == 0
    shown = [x for x in res["seen"] if "start:" in x]  # the start marker's tooltip reached the page as text
    assert shown and "&lt;/script&gt;&lt;script&gt;" in shown[0]
    # and in the static HTML (legend) no payload became markup
    assert "<img src=x" not in s and s.count("<script") == s.count("</script>")

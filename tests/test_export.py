"""GeoJSON and GPX exports parse back to the same points."""
import json
from datetime import datetime, timezone

import numpy as np

from walktraj import export


def _layers(seed=0, n=200):
    rng = np.random.default_rng(seed)
    lat = -33.889 + np.cumsum(rng.normal(0, 1e-5, n))
    lon = 151.193 + np.cumsum(rng.normal(0, 1e-5, n))
    t = np.arange(n) * 0.5
    return {"EKF": (lat, lon, t), "thesis fusion": (lat + 1e-4, lon - 1e-4, t)}


def test_geojson_round_trip(tmp_path):
    L = _layers()
    p = tmp_path / "t.geojson"
    assert export.write_geojson(p, L, {"walk": "w"}) == 400
    back = export.read_geojson(p)
    assert set(back) == set(L)
    for k, (lat, lon, t) in L.items():
        assert np.allclose(back[k][0], lat, atol=0.6e-7) and np.allclose(back[k][1], lon, atol=0.6e-7)
        assert np.allclose(back[k][2], t, atol=1e-3)


def test_geojson_is_rfc7946_lon_lat_order(tmp_path):
    p = tmp_path / "t.geojson"
    export.write_geojson(p, {"a": (np.array([-33.0, -33.1]), np.array([151.0, 151.1]))})
    doc = json.loads(p.read_text())
    assert doc["type"] == "FeatureCollection"
    assert doc["features"][0]["geometry"]["coordinates"][0] == [151.0, -33.0]


def test_non_finite_points_are_dropped_and_counted():
    lat = np.array([1.0, np.nan, 1.2, 1.3])
    lon = np.array([2.0, 2.1, np.inf, 2.3])
    doc = export.to_geojson({"x": (lat, lon)})
    assert doc["features"][0]["properties"]["dropped"] == 2
    assert doc["features"][0]["properties"]["points"] == 2


def test_gpx_round_trip_with_absolute_times(tmp_path):
    L = _layers(1)
    t0 = datetime(2015, 5, 21, 3, 11, 3, tzinfo=timezone.utc)
    p = tmp_path / "t.gpx"
    assert export.write_gpx(p, L, start_utc=t0, name="walk <&>") == 400
    back = export.read_gpx(p)
    assert set(back) == set(L)
    for k, (lat, lon, t) in L.items():
        assert np.allclose(back[k][0], lat, atol=0.6e-7) and np.allclose(back[k][1], lon, atol=0.6e-7)
        secs = np.array([(x - t0).total_seconds() for x in back[k][2]])
        assert np.allclose(secs, t, atol=1e-3)


def test_gpx_without_start_time_has_no_times(tmp_path):
    p = tmp_path / "t.gpx"
    export.write_gpx(p, {"a": (np.array([1.0, 1.1]), np.array([2.0, 2.1]), np.array([0.0, 1.0]))})
    back = export.read_gpx(p)
    assert back["a"][2] == [None, None]


def test_gpx_written_as_one_string_matches_gpxpys_document(tmp_path):
    # The vectorised writer and gpxpy's object-per-point document parse back the same.
    import gpxpy

    L = _layers(2, n=500)
    L["empty"] = (np.array([np.nan]), np.array([1.0]), np.array([0.0]))
    t0 = datetime(2015, 5, 21, 3, 11, 3, 250000, tzinfo=timezone.utc)
    p = tmp_path / "t.gpx"
    assert export.write_gpx(p, L, start_utc=t0, name="walk & 'friends' <1>") == 1000
    ours = gpxpy.parse(p.read_text(encoding="utf-8"))
    ref = gpxpy.parse(export.to_gpx(L, start_utc=t0, name="walk & 'friends' <1>").to_xml(version="1.1"))
    assert ours.name == ref.name == "walk & 'friends' <1>" and ours.creator == "walktraj"
    assert [tr.name for tr in ours.tracks] == [tr.name for tr in ref.tracks] == list(L)
    for a, b in zip(ours.tracks, ref.tracks):
        pa, pb = a.segments[0].points, b.segments[0].points
        assert len(pa) == len(pb)
        assert all(x.latitude == y.latitude and x.longitude == y.longitude and x.time == y.time
                   for x, y in zip(pa, pb))


def test_gpx_times_of_a_non_utc_start_are_written_in_utc(tmp_path):
    from datetime import timedelta

    sydney = timezone(timedelta(hours=10))
    p = tmp_path / "t.gpx"
    export.write_gpx(p, {"a": (np.array([1.0, 1.1]), np.array([2.0, 2.1]), np.array([0.0, 0.5]))},
                     start_utc=datetime(2015, 5, 21, 13, 11, 3, tzinfo=sydney))
    assert "<time>2015-05-21T03:11:03.500000Z</time>" in p.read_text()
    back = export.read_gpx(p)
    assert back["a"][2][0] == datetime(2015, 5, 21, 3, 11, 3, tzinfo=timezone.utc)


def test_gpx_track_name_is_escaped_and_parses_back(tmp_path):
    p = tmp_path / "t.gpx"
    export.write_gpx(p, {"EKF <&> \"fused\"": (np.array([1.0, 1.1]), np.array([2.0, 2.1]))})
    assert "<&>" not in p.read_text()
    assert list(export.read_gpx(p)) == ["EKF <&> \"fused\""]

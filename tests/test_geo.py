"""Geodesy against geographiclib: spherical destination, local plane, round trips, known distances."""
import numpy as np
from geographiclib.geodesic import Geodesic

from walktraj import geo

SYD = (-33.889, 151.193)


def test_known_distance_one_degree_of_latitude_at_equator():
    # WGS84 meridian arc from 0 to 1 degree latitude: 110574.3885 m (known value)
    s, az = geo.inverse_geodesic(0.0, 0.0, 1.0, 0.0)
    assert np.isclose(s, 110574.3885, atol=1e-3)
    assert np.isclose(az, 0.0, atol=1e-9)


def test_geodesic_direct_inverse_round_trip():
    rng = np.random.default_rng(0)
    brg = rng.uniform(0, 360, 50)
    dist = rng.uniform(1, 5000, 50)
    lat2, lon2 = geo.destination_geodesic(SYD[0], SYD[1], brg, dist)
    s, az = geo.inverse_geodesic(SYD[0], SYD[1], lat2, lon2)
    assert np.allclose(s, dist, atol=1e-6)
    assert np.allclose(np.mod(az - brg + 180, 360) - 180, 0, atol=1e-6)


def test_spherical_destination_matches_sphere_great_circle():
    # on the sphere, 90 degrees of arc due north from the equator reaches the pole
    lat2, lon2 = geo.destination_spherical(0.0, 10.0, 0.0, np.pi / 2 * geo.THESIS_EARTH_RADIUS_M)
    assert np.isclose(lat2, 90.0, atol=1e-9)
    # due east along the equator: longitude advances by d/R radians
    d = 1000.0
    lat2, lon2 = geo.destination_spherical(0.0, 10.0, 90.0, d)
    assert np.isclose(lat2, 0.0, atol=1e-12)
    assert np.isclose(lon2 - 10.0, np.degrees(d / geo.THESIS_EARTH_RADIUS_M), rtol=1e-12)


def test_spherical_destination_error_against_exact_is_small_but_nonzero_at_walk_scale():
    brg = np.arange(0, 360, 15.0)
    lat_s, lon_s = geo.destination_spherical(SYD[0], SYD[1], brg, 500.0)
    lat_g, lon_g = geo.destination_geodesic(SYD[0], SYD[1], brg, 500.0)
    err, _ = geo.inverse_geodesic(lat_s, lon_s, lat_g, lon_g)
    # the sphere's scale differs from the ellipsoid's by up to ~0.5 %: metres at 500 m, not centimetres
    assert err.max() < 3.0
    assert err.max() > 0.1


def test_local_plane_round_trip():
    p = geo.LocalPlane(*SYD)
    rng = np.random.default_rng(1)
    e, n = rng.uniform(-3000, 3000, (2, 1000))
    lat, lon = p.to_latlon(e, n)
    e2, n2 = p.to_enu(lat, lon)
    assert np.allclose(e2, e, atol=1e-8) and np.allclose(n2, n, atol=1e-8)


def test_local_plane_axes_agree_with_exact_geodesic_scale():
    p = geo.LocalPlane(*SYD)
    g = Geodesic.WGS84
    north = g.Direct(SYD[0], SYD[1], 0.0, 100.0)
    east = g.Direct(SYD[0], SYD[1], 90.0, 100.0)
    assert np.allclose(p.to_enu(north["lat2"], north["lon2"]), (0.0, 100.0), atol=1e-3)
    assert np.allclose(p.to_enu(east["lat2"], east["lon2"]), (100.0, 0.0), atol=1e-3)


def test_local_plane_error_against_exact_geodesic_over_a_few_km():
    p = geo.LocalPlane(*SYD)
    brg = np.arange(0, 360, 10.0)
    for dist, tol in [(1000.0, 0.1), (3000.0, 1.0)]:
        lat, lon = geo.destination_geodesic(SYD[0], SYD[1], brg, dist)
        e, n = p.to_enu(lat, lon)
        # distance from the origin on the plane vs along the geodesic
        assert np.abs(np.hypot(e, n) - dist).max() < tol
        # and the plane point mapped back vs the exact point
        la2, lo2 = p.to_latlon(dist * np.sin(np.radians(brg)), dist * np.cos(np.radians(brg)))
        err, _ = geo.inverse_geodesic(lat, lon, la2, lo2)
        assert err.max() < tol


def test_simplify_rdp_keeps_corners_and_drops_collinear_points():
    x = np.r_[np.linspace(0, 10, 11), np.full(10, 10.0)]
    y = np.r_[np.zeros(11), np.linspace(1, 10, 10)]
    k = geo.simplify_rdp(x, y, 0.01)
    assert list(k) == [0, 10, 20]


def test_simplify_rdp_skips_nan_points():
    x = np.array([0.0, np.nan, 1.0, 2.0])
    y = np.array([0.0, 5.0, 0.0, 0.0])
    assert list(geo.simplify_rdp(x, y, 0.1)) == [0, 3]

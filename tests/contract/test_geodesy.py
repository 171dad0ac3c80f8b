"""The one flat-earth conversion both processes use (auvlink.geodesy), against pymap3d's geodesics
on the WGS84 ellipsoid, and across the link: the simulator's lat/lon of a position
read back by the autopilot's estimator."""

import math

import pytest

from auvlink.geodesy import latlon_to_ne, ne_to_latlon, radii_m
from sitl.plant.environment import Environment

pymap3d = pytest.importorskip("pymap3d")
from pymap3d.vincenty import vdist  # noqa: E402

ORIGINS = [(47.6, -122.3), (0.0, 0.0), (-33.9, 151.2), (71.0, 25.8), (10.0, 179.99)]


@pytest.mark.parametrize("lat0, lon0", ORIGINS)
@pytest.mark.parametrize("bearing_deg", [0.0, 45.0, 90.0, 135.0, 243.4])
def test_flat_earth_is_the_ellipsoid_to_first_order(lat0, lon0, bearing_deg):
    """Geodesic distance and azimuth (pymap3d's Vincenty) from the origin to the converted point:
    a flat-earth projection is exact to first order in distance/R, so at 1 km it is right to
    centimetres and the error grows as the square of the distance (off the meridian and the
    parallel it is the convergence of the meridians, ≈ d²·tan φ / 2R: metres at 10 km)."""
    def errors(d_m: float) -> tuple[float, float]:
        b = math.radians(bearing_deg)
        lat, lon = ne_to_latlon(d_m * math.cos(b), d_m * math.sin(b), lat0, lon0)
        dist, az = vdist(lat0, lon0, lat, lon)
        az_err = (float(az) - bearing_deg + 180.0) % 360.0 - 180.0
        return abs(float(dist) - d_m) + d_m * abs(math.radians(az_err)), az_err

    second_order_m = (1_000.0 ** 2) * (1.0 + abs(math.tan(math.radians(lat0)))) / 6.371e6
    err_1km, _ = errors(1_000.0)
    assert err_1km < second_order_m and err_1km < 0.7                 # ≤ 0.23 m at 71° N, mm at the equator
    err_10km, _ = errors(10_000.0)
    assert err_10km < 0.01 or 30.0 < err_10km / err_1km < 300.0      # second order: ×100 for ×10


@pytest.mark.parametrize("lat0, lon0", ORIGINS)
def test_along_the_meridian_and_the_parallel_it_holds_to_centimetres_at_10_km(lat0, lon0):
    for north_m, east_m in [(10_000.0, 0.0), (0.0, 10_000.0), (-10_000.0, 0.0), (0.0, -10_000.0)]:
        lat, lon = ne_to_latlon(north_m, east_m, lat0, lon0)
        dist, _ = vdist(lat0, lon0, lat, lon)
        assert abs(float(dist) - 10_000.0) < 0.1


def test_radii_of_curvature_are_wgs84s():
    m0, n0 = radii_m(0.0)
    assert m0 == pytest.approx(6_335_439.327, abs=1e-3) and n0 == pytest.approx(6_378_137.0, abs=1e-6)
    m90, n90 = radii_m(90.0)
    assert m90 == pytest.approx(n90) == pytest.approx(6_399_593.626, abs=1e-3)


@pytest.mark.parametrize("lat0, lon0", ORIGINS)
def test_the_simulator_and_the_autopilot_agree_to_a_centimetre_at_10_km(lat0, lon0):
    from autopilot.navigation import estimator

    env = Environment(origin_lat_deg=lat0, origin_lon_deg=lon0)
    for north_m, east_m in [(10_000.0, 0.0), (0.0, -10_000.0), (7_071.0, 7_071.0)]:
        lat, lon, _ = env.ned_to_geodetic((north_m, east_m, 3.0))
        # quantised as HIL_GPS carries it (degE7 integers)
        lat_q, lon_q = round(lat * 1e7) / 1e7, round(lon * 1e7) / 1e7
        n_back, e_back = estimator.latlon_to_ne(lat_q, lon_q, lat0, lon0)
        assert math.hypot(n_back - north_m, e_back - east_m) < 0.01


def test_longitudes_wrap_and_offsets_cross_the_antimeridian_the_short_way():
    lat, lon = ne_to_latlon(0.0, 2_000.0, 0.0, 179.99)
    assert -180.0 <= lon < -179.97
    assert latlon_to_ne(0.0, -179.9999, 0.0, 179.9999)[1] == pytest.approx(22.26, rel=1e-2)


def test_arrays_of_offsets_give_each_ones_own_latlon_bit_for_bit():
    import numpy as np

    north = np.array([0.0, -0.0, 1.5, -1.0e4, 2.0e5, 123.456])
    east = np.array([0.0, -0.0, -2.25, 3.0e4, -4.0e7, 1.0e7])    # the last two wrap
    for lat0, lon0 in ((47.6, -122.3), (-33.9, 179.99), (0.0, -180.0)):
        lat, lon = ne_to_latlon(north, east, lat0, lon0)
        one = [ne_to_latlon(n, e, lat0, lon0) for n, e in zip(north.tolist(), east.tolist())]
        assert lat.tolist() == [p[0] for p in one] and lon.tolist() == [p[1] for p in one]
        assert [math.copysign(1, v) for v in lon] == [math.copysign(1, p[1]) for p in one]

import numpy as np
import pytest

from navpdr.errors import InputError
from navpdr.geo import LocalFrame, angle_diff_deg, bearing_deg, haversine_m


def test_enu_round_trip_below_a_millimetre_within_50_km() -> None:
    frame = LocalFrame(34.982, 135.964)
    rng = np.random.default_rng(1)
    e = rng.uniform(-50_000, 50_000, 2000)
    n = rng.uniform(-50_000, 50_000, 2000)
    keep = np.hypot(e, n) <= 50_000
    lat, lon = frame.to_latlon(e[keep], n[keep])
    e2, n2 = frame.to_enu(lat, lon)
    assert np.max(np.hypot(e2 - e[keep], n2 - n[keep])) < 1e-3
    lat2, lon2 = frame.to_latlon(e2, n2)
    assert np.max(haversine_m(lat, lon, lat2, lon2)) < 1e-3


def test_origin_maps_to_zero_and_axes_point_east_and_north() -> None:
    frame = LocalFrame(47.4070, 8.5120)
    e, n = frame.to_enu(47.4070, 8.5120)
    assert abs(e) < 1e-9 and abs(n) < 1e-9
    e, n = frame.to_enu(47.4070 + 0.001, 8.5120)  # 0.001 deg north ~ 111.2 m
    assert abs(e) < 1e-6 and n == pytest.approx(111.2, abs=0.2)
    e, n = frame.to_enu(47.4070, 8.5120 + 0.001)  # 0.001 deg east ~ 75.4 m at 47.4 N
    assert e == pytest.approx(75.4, abs=0.3) and abs(n) < 0.01


def test_enu_distances_agree_with_haversine_to_a_tenth_of_a_percent() -> None:
    frame = LocalFrame(39.951, 116.332)
    lat, lon = frame.to_latlon(np.array([0.0, 3000.0]), np.array([0.0, -4000.0]))
    assert haversine_m(lat[0], lon[0], lat[1], lon[1]) == pytest.approx(5000.0, rel=1e-3)


def test_bearing_and_angle_difference() -> None:
    np.testing.assert_allclose(bearing_deg([0, 1, 0, -1], [1, 0, -1, 0]), [0, 90, 180, 270])
    np.testing.assert_allclose(angle_diff_deg([10, 350, 180], [350, 10, 0]), [20, -20, -180])


def test_bad_origin_is_rejected() -> None:
    with pytest.raises(InputError, match="latitude"):
        LocalFrame(91.0, 0.0)


def test_a_frame_from_numpy_scalars_works_as_from_floats() -> None:
    import numpy as np

    from navpdr.geo import LocalFrame

    a = LocalFrame(np.float64(34.982), np.float64(135.964))
    b = LocalFrame(34.982, 135.964)
    assert type(a.lat0_deg) is float and a.to_enu(35.0, 136.0) == b.to_enu(35.0, 136.0)


def test_local_frame_pipelines_equal_the_crs_transformers() -> None:
    """LocalFrame builds its transformers from PROJ pipelines: the same definitions and bit-identical results
    as Transformer.from_crs between EPSG:4326 and the frame's CRS (what it used before), at many origins."""
    import numpy as np
    from pyproj import Transformer

    rng = np.random.default_rng(7)
    for k in range(40):
        lat0, lon0 = float(rng.uniform(-80, 80)), float(rng.uniform(-180, 180))
        if k % 2:
            lat0, lon0 = round(lat0, 5), round(lon0, 5)
        frame = LocalFrame(lat0, lon0)
        fwd = Transformer.from_crs("EPSG:4326", frame.crs, always_xy=True)
        inv = Transformer.from_crs(frame.crs, "EPSG:4326", always_xy=True)
        assert frame._fwd.definition == fwd.definition and frame._inv.definition == inv.definition
        lat = lat0 + rng.uniform(-0.05, 0.05, 200)
        lon = lon0 + rng.uniform(-0.05, 0.05, 200)
        e, n = frame.to_enu(lat, lon)
        e2, n2 = fwd.transform(lon, lat)
        assert np.array_equal(e, e2) and np.array_equal(n, n2)
        la, lo = frame.to_latlon(e, n)
        lo2, la2 = inv.transform(e, n)
        assert np.array_equal(la, la2) and np.array_equal(lo, lo2)

from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import WalkFormatError
from navpdr.walk import Positions, Stream, Walk, read_walk, write_walk


def make_walk(n: int = 500, rate: float = 50.0) -> Walk:
    rng = np.random.default_rng(7)
    t = np.arange(n) / rate + 0.123456789
    acc = rng.normal(0, 0.5, (n, 3)) + [0.1, 0.3, 9.8]
    gyro_t = t[::2] + 0.001
    gyro = rng.normal(0, 0.05, (gyro_t.size, 3))
    mag = rng.normal(0, 1, (n, 3)) + [10.0, 25.0, -40.0]
    gnss_t = np.arange(0, n / rate, 1.0) + 0.5
    gnss = Positions(
        gnss_t,
        34.98 + 1e-5 * np.arange(gnss_t.size),
        135.96 + 1e-6 * np.arange(gnss_t.size),
        np.where(np.arange(gnss_t.size) % 3 == 0, np.nan, 4.2),
        "gnss",
    )
    ref = Positions(gnss_t[::2], gnss.lat_deg[::2], gnss.lon_deg[::2], None, "ref")
    steps = t[25::27]
    return Walk(
        Stream(t, acc, "acc"),
        Stream(gyro_t, gyro, "gyro"),
        Stream(t, mag, "mag"),
        gnss,
        ref,
        steps,
        {"source": "test", "device": "unit test phone"},
    )


def assert_same(a: Walk, b: Walk) -> None:
    for name in ("acc", "gyro", "mag"):
        sa, sb = getattr(a, name), getattr(b, name)
        assert (sa is None) == (sb is None)
        if sa is not None:
            np.testing.assert_array_equal(sa.t_s, sb.t_s)
            np.testing.assert_array_equal(sa.xyz, sb.xyz)
    for name in ("gnss", "ref"):
        pa, pb = getattr(a, name), getattr(b, name)
        assert (pa is None) == (pb is None)
        if pa is not None:
            np.testing.assert_array_equal(pa.t_s, pb.t_s)
            np.testing.assert_array_equal(pa.lat_deg, pb.lat_deg)
            np.testing.assert_array_equal(pa.lon_deg, pb.lon_deg)
            np.testing.assert_array_equal(pa.acc_m, pb.acc_m)
    np.testing.assert_array_equal(a.ref_steps_t_s, b.ref_steps_t_s)
    assert dict(a.meta) == dict(b.meta)


def test_round_trip_is_lossless(tmp_path: Path) -> None:
    w = make_walk()
    write_walk(w, tmp_path / "a.csv")
    r = read_walk(tmp_path / "a.csv")
    assert_same(w, r)
    write_walk(r, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


def test_minimal_walk_has_only_time_and_accelerometer(tmp_path: Path) -> None:
    p = tmp_path / "w.csv"
    p.write_text("t,ax,ay,az\n0,0,0,9.8\n0.02,0,0.1,9.7\n0.04,0.1,0,9.9\n")
    w = read_walk(p)
    assert len(w.acc) == 3 and w.gyro is None and w.mag is None and w.gnss is None
    assert w.acc.rate_hz == pytest.approx(50.0)
    assert w.duration_s == pytest.approx(0.04)


def test_header_metadata_and_groups_in_separate_rows(tmp_path: Path) -> None:
    p = tmp_path / "w.csv"
    p.write_text(
        "# source: me\n# t0_unix_s: 1650000000\n# a free note\n"
        "t,ax,ay,az,lat,lon,acc_m\n0,0,0,9.8,,,\n0.5,,,,35.0,135.0,\n1.0,0,0,9.8,35.00001,135.0,3\n"
    )
    w = read_walk(p)
    assert w.meta["source"] == "me" and w.meta["note"] == "a free note"
    assert w.start_time is not None and w.start_time.year == 2022
    assert w.gnss is not None and len(w.gnss) == 2
    np.testing.assert_array_equal(w.gnss.t_s, [0.5, 1.0])
    assert np.isnan(w.gnss.acc_m[0]) and w.gnss.acc_m[1] == 3.0


def test_walk_dated_by_day_when_no_unix_time() -> None:
    w = make_walk(20).with_meta(date="2017-04-28")
    assert w.start_time is not None and (w.start_time.year, w.start_time.month, w.start_time.day) == (2017, 4, 28)
    assert make_walk(20).with_meta(date="not a date").start_time is None


def test_stream_resample_and_window() -> None:
    s = Stream(np.array([0.0, 1.0, 2.0]), np.array([[0, 0, 0], [1, 2, 3], [2, 4, 6]], dtype=float))
    r = s.resample(4.0)
    assert len(r) == 9
    np.testing.assert_allclose(r.xyz[2], [0.5, 1.0, 1.5])
    assert len(s.window(0.5, 2.0)) == 1


BAD = {
    "missing t": ("ax,ay,az\n0,0,9.8\n", "missing required column"),
    "missing accelerometer": ("t,ax,ay\n0,0,9.8\n", "missing required column"),
    "non-numeric": (
        "t,ax,ay,az\n0,0,0,9.8\n1,0,abc,9.8\n",
        "non-numeric value 'abc' in column 'ay' at line 3",
    ),
    "nan": ("t,ax,ay,az\n0,0,0,9.8\n1,0,nan,9.8\n", "NaN/inf value 'nan'"),
    "inf": ("t,ax,ay,az\n0,0,0,9.8\n1,0,inf,9.8\n", "NaN/inf value"),
    "decreasing": ("t,ax,ay,az\n0,0,0,9.8\n2,0,0,9.8\n1,0,0,9.8\n", "timestamps decrease at line 4"),
    "duplicate": ("t,ax,ay,az\n0,0,0,9.8\n1,0,0,9.8\n1,0,0,9.8\n", "duplicate timestamp"),
    "lat range": ("t,ax,ay,az,lat,lon\n0,0,0,9.8,95,135\n", "latitude 95"),
    "lon range": ("t,ax,ay,az,lat,lon\n0,0,0,9.8,35,200\n", "longitude 200"),
    "partial group": ("t,ax,ay,az\n0,0,,9.8\n", "fills only part"),
    "header only": ("t,ax,ay,az\n", "no data rows"),
    "unknown column": ("t,ax,ay,az,bogus\n0,0,0,9.8,1\n", "unknown column"),
    "acc in g": ("t,ax,ay,az\n0,0,0,1.0\n1,0,0,1.0\n", "units of g"),
    "gravity removed": ("t,ax,ay,az\n0,0,0,0.1\n1,0,0,0.2\n", "gravity removed"),
    "mag in gauss": ("t,ax,ay,az,mx,my,mz\n0,0,0,9.8,0.2,0.3,0.1\n", "gauss"),
    "gyro in deg/s": ("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,30,40,0\n", "degrees/s"),
    "bad ref_step": ("t,ax,ay,az,ref_step\n0,0,0,9.8,2\n", "ref_step must be"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_walk_files_raise_one_clear_error(tmp_path: Path, case: str) -> None:
    text, message = BAD[case]
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(WalkFormatError, match=message.replace("(", r"\(")) as info:
        read_walk(p)
    assert "\n" not in str(info.value)


def test_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(WalkFormatError.__mro__[1], match="not found"):
        read_walk(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(WalkFormatError.__mro__[1], match="empty"):
        read_walk(tmp_path / "empty.csv")


def test_failed_write_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import pandas as pd

    def boom(*a: object, **k: object) -> None:
        raise RuntimeError("disk full")

    monkeypatch.setattr(pd.DataFrame, "to_csv", boom)
    with pytest.raises(RuntimeError):
        write_walk(make_walk(50), tmp_path / "out.csv")
    assert list(tmp_path.iterdir()) == []


def test_a_part_of_a_walk_may_hold_fixes_only_and_a_whole_walk_may_not(tmp_path: Path) -> None:
    from navpdr.walk import walk_from_text

    text = "t,ax,ay,az,lat,lon,acc_m\n1.0,,,,35.0,135.9,5\n2.0,,,,35.00001,135.9,5\n"
    f = tmp_path / "fixes.csv"
    f.write_text(text)
    for read in (lambda **k: read_walk(f, **k), lambda **k: walk_from_text(text, str(f), **k)):
        with pytest.raises(WalkFormatError, match="no accelerometer samples"):
            read()
        part = read(part=True)
        assert part is not None and part.part and len(part.acc) == 0 and len(part.gnss) == 2
        assert (part.t_start_s, part.t_end_s) == (1.0, 2.0)
    acc = Stream(np.array([0.0, 0.5, 3.0]), np.tile([0.0, 0.0, 9.8], (3, 1)), "acc")
    gnss = Positions(np.array([1.0, 2.0]), np.array([35.0, 35.0]), np.array([135.9, 135.9]), np.array([5.0, 5.0]))
    w = Walk(acc=acc, gnss=gnss)
    assert not w.part
    gap = w.window(1.0, 2.5)  # the accelerometer's gap: the window is a part with fixes only
    assert gap.part and len(gap.acc) == 0 and list(gap.gnss.t_s) == [1.0, 2.0]
    with pytest.raises(WalkFormatError, match="no accelerometer samples"):
        Walk(acc=gap.acc, gnss=gnss)
    with pytest.raises(WalkFormatError, match="holds no samples"):
        w.window(1.2, 1.8).t_start_s  # noqa: B018 (the property raises)


def test_sensor_pauses_are_found_on_the_accelerometer_and_the_gyro() -> None:
    from navpdr.walk import SENSOR_GAP_S

    t = np.arange(0.0, 30.0, 0.02)
    ta = t[(t < 10.0) | (t >= 14.0)]  # the accelerometer pauses 4 s
    tg = t[(t < 20.0) | (t >= 19.9 + SENSOR_GAP_S)]  # the gyro: samples 0.92 s apart, not a pause
    tg = tg[(tg < 25.0) | (tg >= 27.5)]  # and 2.5 s
    w = Walk(acc=Stream(ta, np.tile([0.0, 0.0, 9.8], (ta.size, 1)), "acc"), gyro=Stream(tg, np.zeros((tg.size, 3))))
    assert [(round(a, 2), round(b, 2)) for a, b in w.sensor_gaps()] == [(9.98, 14.0), (24.98, 27.5)]
    inside = w.acc.inside_gaps([9.98, 10.0, 13.99, 14.0, 20.0], SENSOR_GAP_S)
    assert inside.tolist() == [False, True, True, False, False]  # strictly between the samples either side


def test_a_slowly_sampled_stream_pauses_only_over_several_of_its_intervals() -> None:
    t = np.arange(0.0, 60.0, 1.5)  # a magnetometer at 0.67 Hz: 1.5 s between samples is its rate, no pause
    assert Stream(t, np.zeros((t.size, 3)), "mag").gaps(1.0) == []
    cut = t[(t < 30.0) | (t >= 40.0)]  # 12 s without a sample: more than 5 of its intervals
    s = Stream(cut, np.zeros((cut.size, 3)), "mag")
    assert s.gaps(1.0) == [(28.5, 40.5)]
    assert s.inside_gaps([10.0, 29.0, 40.0], 1.0).tolist() == [False, True, True]

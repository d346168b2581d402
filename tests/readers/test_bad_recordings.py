"""Readers on recordings a hostile user (or a strange phone) produces: nothing shifted, dropped silently, or
misread as a unit problem."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import NavpdrWarning
from navpdr.readers.getsensordata import read_getsensordata
from navpdr.readers.phyphox import read_phyphox
from navpdr.readers.shanghai import read_shanghai
from tests.readers.test_getsensordata import write_log
from tests.readers.test_phyphox import write_phyphox


def test_getsensordata_long_gyro_line_does_not_shift_the_columns(tmp_path: Path) -> None:
    write_log(tmp_path / "log.txt")
    lines = (tmp_path / "log.txt").read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("GYRO;"))
    lines[i] += ";1" * 40  # far more than the 32 fields of any line type
    (tmp_path / "long.txt").write_text("\n".join(lines) + "\n")
    w = read_getsensordata(tmp_path / "long.txt")
    ref = read_getsensordata(tmp_path / "log.txt")
    assert w.gyro is not None and ref.gyro is not None and len(w.gyro) == len(ref.gyro) == 100
    np.testing.assert_array_equal(w.gyro.xyz, ref.gyro.xyz)
    assert w.t_start_s == ref.t_start_s


def test_phyphox_all_zero_magnetometer_is_dropped_with_a_note(tmp_path: Path) -> None:
    write_phyphox(tmp_path / "e")
    mag = tmp_path / "e" / "Magnetometer.csv"
    rows = mag.read_text().splitlines()
    zero = [",".join([r.split(",")[0], "0", "0", "0"]) for r in rows[1:]]
    mag.write_text("\n".join([rows[0], *zero]) + "\n")
    w = read_phyphox(tmp_path / "e")
    assert w.mag is None
    assert "mag: dropped, all" in w.meta["converted"] and "0 µT" in w.meta["converted"]


def test_shanghai_degrees_where_radians_belong_are_read_as_degrees_with_a_warning(tmp_path: Path) -> None:
    rows = ["0 1000 31.2 121.58 16.3 0.1 0 0 1.86 0 0"]
    rows += [f"1 {1005 + 20 * i} 0.1 0.2 -9.8 0.01 0.02 0.03 10.0 20.0 30.0" for i in range(10)]
    rows += ["0 2000 31.2001 121.5801 16.3 0 0 0 1.86 0 0"]
    (tmp_path / "2017_4_28_9.log").write_text("\n".join(rows) + "\n")
    with pytest.warns(NavpdrWarning, match="beyond radians"):
        w = read_shanghai(tmp_path / "2017_4_28_9.log")
    assert w.gnss is not None and len(w.gnss) == 2
    np.testing.assert_allclose(w.gnss.lat_deg, [31.2, 31.2001])
    assert "read as degrees" in w.meta["converted"]


def test_shanghai_radians_give_no_warning(tmp_path: Path) -> None:
    rows = ["0 1000 0.5445146006 2.1219933161 16.3 0.1 0 0 1.86 0 0"]
    rows += [f"1 {1005 + 20 * i} 0.1 0.2 -9.8 0.01 0.02 0.03 10.0 20.0 30.0" for i in range(10)]
    (tmp_path / "2017_4_28_9.log").write_text("\n".join(rows) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error", NavpdrWarning)
        w = read_shanghai(tmp_path / "2017_4_28_9.log")
    assert w.gnss is not None and len(w.gnss) == 1

"""bench.sensor_gap: the sensors' rows in the gap are gone, everything else is the walk's."""

from __future__ import annotations

import numpy as np
import pytest

from bench.sensor_gap import without_sensors
from navpdr.walk import Positions, Stream, Walk


def test_the_gap_removes_the_sensor_rows_and_keeps_the_fixes() -> None:
    t = np.arange(0.0, 20.0, 0.02)
    acc = Stream(t, np.tile([0.0, 0.0, 9.8], (t.size, 1)), "acc")
    gyro = Stream(t, np.zeros((t.size, 3)), "gyro")
    fixes = np.arange(0.0, 20.0, 1.0)
    gnss = Positions(fixes, np.full(fixes.size, 35.0), np.full(fixes.size, 135.9), np.full(fixes.size, 5.0))
    w = Walk(acc=acc, gyro=gyro, gnss=gnss, meta={"source": "test"})
    g = without_sensors(w, 5.0, 3.0)
    for s in (g.acc, g.gyro):
        assert s is not None
        assert not np.any((s.t_s >= 5.0) & (s.t_s < 8.0))
        assert len(s) == t.size - 150  # 3 s at 50 Hz
        k = int(np.argmax(np.diff(s.t_s)))
        assert (s.t_s[k], s.t_s[k + 1]) == pytest.approx((4.98, 8.0))
    assert g.mag is None and g.gnss is w.gnss and g.meta == w.meta
    assert len(without_sensors(w, 5.0, 0.0).acc) == t.size

"""The stream PDR across a posture change after GNSS is lost: the walking direction carried across the change,
the new posture's offset learned from the steps after it, the old posture's offset back on the return; an
undetermined change keeps the offset before and warns."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.pdr.stream import StreamPdr
from navpdr.pdr.stream_posture import CausalPosture
from navpdr.walk import Walk


@pytest.fixture(scope="module")
def pocketed() -> tuple[Walk, np.ndarray, np.ndarray]:
    """test_fusion's pocketed walk: hand to pocket at a fifth (after GNSS ends at 60 s), back at three quarters,
    a corner in the pocket stretch; (walk, true step times, true walking directions)."""
    from navpdr.geo import LocalFrame
    from navpdr.sim import SimConfig
    from navpdr.sim.route import Route
    from navpdr.sim.simulate import simulate

    lat0, lon0 = 35.0, 135.96
    route = Route.from_polyline([[0, 0], [0, 260], [220, 260]], LocalFrame(lat0, lon0))
    cfg = SimConfig(seed=6, attitude="flat", attitude_mid="pocket", attitude_mid_span=(0.2, 0.75),
                    start_latlon=(lat0, lon0), gnss_until_s=60.0, pause_prob=0.0)  # fmt: skip
    sim = simulate(None, cfg, route=route)
    return sim.walk, np.array([s.t for s in sim.truth.steps]), np.array([s.heading_deg for s in sim.truth.steps])


def test_a_phone_pocketed_after_gnss_loss_keeps_the_walking_direction(
    pocketed: tuple[Walk, np.ndarray, np.ndarray],
) -> None:
    walk, t_true, h_true = pocketed
    pdr = StreamPdr(start_time=walk.start_time)
    steps, t = [], walk.t_start_s
    while t <= walk.t_end_s:
        steps += pdr.feed(walk.window(t, t + 1.0))
        t += 1.0
    recs = pdr.to_json()["posture_offsets"]
    assert pdr.frozen and len(recs) == 2 and all(r["determined"] for r in recs) and pdr.warnings == []
    assert recs[0]["note"] == "carried across" and recs[1]["note"].startswith("back in a posture held before")
    assert max(s.decided_s - s.t_s for s in steps) <= 0.5
    ts, hs = np.array([s.t_s for s in steps]), np.array([s.heading_deg for s in steps])
    k = np.clip(np.searchsorted(t_true, ts), 0, t_true.size - 1)
    err = np.abs((hs - h_true[k] + 180.0) % 360.0 - 180.0)
    (_, b0), (a1, b1) = (r["span_s"] for r in recs)
    # with the hand's offset kept, the pocket stretch was 160-170° off (this seed's pocket points backwards)
    assert np.median(err[(ts > b0) & (ts < a1)]) < 15.0
    assert np.median(err[ts > b0][:10]) < 15.0  # the carried steps right after the change
    assert np.median(err[ts > b1]) < 10.0


def _rows(change_s: tuple[float, float], end_s: float = 40.0) -> np.ndarray:
    """50 Hz buffer rows (t, acc xyz, and NaN for the rest): gravity on +z before ``change_s``, on +y after."""
    t = np.arange(0.0, end_s, 0.02)
    acc = np.zeros((t.size, 3))
    before = t < change_s[0]
    acc[before, 2] = 9.81
    acc[~before, 1] = 9.81
    return np.column_stack([t, acc, np.full((t.size, 9), np.nan)])


def _walk_through(posture: CausalPosture, after_device: list[float], calibrated_deg: float) -> list[float]:
    """Steps every 0.5 s: device heading 0° before a change at 10-12 s, ``after_device`` after it; the
    walking directions given out after the change."""
    out = []
    for t in np.arange(4.0, 10.0, 0.5):
        posture.heading(float(t), float(t) + 0.2, 0.0, calibrated_deg)
    assert posture.on_batch((10.0, 12.0), calibrated_deg) == pytest.approx(12.5)
    for i, dev in enumerate(after_device):
        t = 12.6 + 0.5 * i
        out.append(posture.heading(t, t + 0.2, dev, calibrated_deg))
    return out


def test_the_offset_after_a_change_is_carried_then_learned() -> None:
    posture = CausalPosture(lambda: _rows((10.0, 12.0)))
    out = _walk_through(posture, [100.0] * 16, calibrated_deg=20.0)
    assert out[0] == pytest.approx(20.0)  # the walking direction before, carried
    assert out[-1] == pytest.approx(20.0)  # device 100° + the learned offset −80°
    assert posture.offset_deg == pytest.approx(-80.0) and posture.warnings == []


def test_an_undetermined_change_keeps_the_offset_before_and_warns() -> None:
    posture = CausalPosture(lambda: _rows((10.0, 12.0)))
    turning = [100.0 + 20.0 * i for i in range(16)]  # a turn through the change: the steps after never agree
    out = _walk_through(posture, turning, calibrated_deg=20.0)
    assert posture.offset_deg == pytest.approx(20.0)
    assert out[-1] == pytest.approx((turning[-1] + 20.0) % 360.0)
    assert len(posture.warnings) == 1 and "offset before, 20°, is used" in posture.warnings[0]
    assert not posture.records[-1].determined


def test_gravity_back_where_it_was_is_no_posture_change() -> None:
    rows = _rows((10.0, 12.0))
    rows[:, 1:4] = [0.0, 0.0, 9.81]
    posture = CausalPosture(lambda: rows)
    for t in np.arange(4.0, 10.0, 0.5):
        posture.heading(float(t), float(t) + 0.2, 0.0, 20.0)
    assert posture.on_batch((10.0, 12.0), 20.0) is None
    assert posture.heading(13.0, 13.2, 50.0, 20.0) == pytest.approx(70.0)

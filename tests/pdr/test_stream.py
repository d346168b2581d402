"""The causal stream PDR: steps within 0.5 s, independent of the batching, calibration frozen at GNSS loss,
and close to the batch fusion PDR on the shipped simulated walk."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from navpdr.errors import ConfigError
from navpdr.pdr.stream import StreamPdr, StreamPdrConfig, stream_walk
from navpdr.walk import Walk, read_walk

ROUTE = Path(__file__).resolve().parents[2] / "routes" / "kusatsu-bkc-walk.csv"


@pytest.fixture(scope="module")
def walk() -> Walk:
    if not ROUTE.is_file():
        pytest.skip("routes/kusatsu-bkc-walk.csv is not in the checkout")
    return read_walk(ROUTE).window(0.0, 120.0)  # walking from ~4 s, GNSS lost at ~60 s


def test_steps_are_out_within_half_a_second_and_counted(walk: Walk) -> None:
    steps = stream_walk(walk, 1.0)
    assert max(s.decided_s - s.t_s for s in steps) <= 0.5
    assert walk.ref_steps_t_s is not None
    truth = walk.ref_steps_t_s
    assert abs(len(steps) - truth.size) <= 3
    t = np.array([s.t_s for s in steps])
    nearest = np.abs(t[:, None] - truth[None, :]).min(axis=1)
    assert np.median(nearest) < 0.1


def test_batching_does_not_change_the_steps(walk: Walk) -> None:
    a, b = stream_walk(walk, 1.0), stream_walk(walk, 0.37)
    assert [s.t_s for s in a] == [s.t_s for s in b]  # the detector's state carries across batches exactly
    d = np.abs((np.array([s.heading_deg for s in a]) - [s.heading_deg for s in b] + 180) % 360 - 180)
    assert np.median(d) < 1.0  # refits fall at batch ends, so the calibration differs a little


def test_causal_a_prefix_gives_the_same_first_steps(walk: Walk) -> None:
    whole = stream_walk(walk, 1.0)
    part = stream_walk(walk.window(0.0, 30.0), 1.0)
    assert [(s.t_s, s.heading_deg, s.length_m) for s in part] == [
        (s.t_s, s.heading_deg, s.length_m) for s in whole[: len(part)]
    ]


def test_calibration_learned_with_gnss_then_frozen(walk: Walk) -> None:
    pdr = StreamPdr(start_time=walk.start_time)
    steps = []
    t = 0.0
    while t < 120.0:
        steps += pdr.feed(walk.window(t, t + 1.0))
        t += 1.0
    assert pdr.frozen and pdr.cal.fits >= 3 and pdr.cal.fit is not None
    assert 0.6 < pdr.cal.step_length_m < 0.85
    frozen = [s for s in steps if s.frozen]
    assert frozen and len({s.length_m for s in frozen}) == 1
    assert all(s.fix is None for s in frozen)  # no fix used after GNSS is lost
    assert any(s.fix is not None for s in steps if not s.frozen)
    assert pdr.to_json()["frozen"] is True


def test_heading_close_to_the_batch_fusion_pdr(walk: Walk) -> None:
    from navpdr.matching.match import matching_pdr_config
    from navpdr.pdr import run

    track = run(read_walk(ROUTE), matching_pdr_config()).track
    steps = stream_walk(read_walk(ROUTE), 1.0)
    ts, hs = np.array([s.t_s for s in steps]), np.array([s.heading_deg for s in steps])
    k = np.abs(ts[:, None] - track.t_s[None, :]).argmin(axis=0)
    ok = np.abs(ts[k] - track.t_s) < 0.25
    d = np.abs((hs[k] - track.heading_deg + 180) % 360 - 180)[ok]
    assert ok.mean() > 0.99 and abs(len(steps) - len(track)) <= 3
    assert np.median(d) < 6.0 and np.percentile(d, 95) < 20.0


def test_config_validated() -> None:
    with pytest.raises(ConfigError):
        StreamPdrConfig(peak_window_s=0.6)
    with pytest.raises(ConfigError):
        StreamPdrConfig(band_hz=(3.0, 1.0))


def test_an_undated_walk_is_taken_at_the_fixed_epoch_as_the_batch_pdr_takes_it(walk: Walk) -> None:
    # today's date would give other headings for the same samples on another day or after a server restart
    from dataclasses import replace

    from navpdr.pdr.declination import UNDATED_EPOCH

    assert StreamPdr().start_time == UNDATED_EPOCH
    meta = {k: v for k, v in walk.meta.items() if k not in ("t0_unix_s", "date")}
    undated = replace(walk, meta=meta)
    assert undated.start_time is None
    dated = stream_walk(replace(walk, meta={**meta, "t0_unix_s": str(UNDATED_EPOCH.timestamp())}))
    assert [s.heading_deg for s in stream_walk(undated)] == [s.heading_deg for s in dated]

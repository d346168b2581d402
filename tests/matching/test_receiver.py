"""The receiver's lag and smoothing, learned by the PDR, undone before matching (navpdr.matching.receiver)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.geo import LocalFrame
from navpdr.matching import MatchConfig
from navpdr.matching.match import match_walk
from navpdr.matching.receiver import MAX_UNDONE_SPEED_MPS, undo_receiver, unfilter_fix
from navpdr.walk import Positions
from tests.matching.nets import LAT0, LON0

FRAME = LocalFrame(LAT0, LON0)
SPEED = 1.3  # m/s, east


def _low_passed(x: np.ndarray, tau_s: float) -> np.ndarray:
    """A 1 Hz first-order low-pass from rest, as a receiver's position filter."""
    if tau_s <= 0:
        return x
    a = math.exp(-1.0 / tau_s)
    y = np.empty_like(x)
    y[0] = x[0]
    for k in range(1, x.size):
        y[k] = a * y[k - 1] + (1.0 - a) * x[k]
    return y


def _fixes(east_m: np.ndarray, t_s: np.ndarray) -> Positions:
    lat, lon = FRAME.to_latlon(east_m, np.zeros_like(east_m))
    return Positions(t_s, lat, lon, np.full(t_s.size, 5.0), "gnss")


def _walk_east(lag_s: float, tau_s: float, noise_m: float = 0.0) -> tuple[Positions, np.ndarray, np.ndarray]:
    """(fixes, true east at the fix times, times): a walker standing 10 s, then east at SPEED, seen by a
    receiver that reports ``lag_s`` late and low-passes with ``tau_s``; ``noise_m`` white noise after it."""
    t = np.arange(0.0, 70.0, 1.0)
    true = np.where(t > 10.0, SPEED * (t - 10.0), 0.0)
    seen = _low_passed(np.where(t - lag_s > 10.0, SPEED * (t - lag_s - 10.0), 0.0), tau_s)
    seen = seen + np.random.default_rng(0).normal(0.0, noise_m, t.size) if noise_m else seen
    return _fixes(seen, t), true, t


def _collection(delay_s: float, tau_s: float, used: bool = True) -> dict[str, object]:
    lag: dict[str, object] = {"delay_s": delay_s, "residual_m": 0.1, "residual_none_m": 3.0, "used": used}
    return {"gnss_delay": lag | ({"smoothing_s": tau_s} if tau_s else {})}


def _east(p: Positions) -> np.ndarray:
    return FRAME.to_enu(p.lat_deg, p.lon_deg)[0]


def test_a_lagged_smoothed_receiver_is_undone_to_the_walker() -> None:
    fixes, true, t = _walk_east(lag_s=1.0, tau_s=12.0)
    assert np.max(true[-20:] - _east(fixes)[-20:]) > 14.0  # raw: ~τ + lag seconds behind at walking pace
    undone, note = undo_receiver(fixes, _collection(1.0, 12.0), FRAME)
    assert note == {"delay_s": 1.0, "smoothing_s": 12.0, "undone": True}
    assert undone is not None
    walker = np.interp(undone.t_s, t, true)  # undone fixes are re-timed 1 s earlier
    assert np.max(np.abs(_east(undone)[15:-2] - walker[15:-2])) < 1.0


def test_a_plain_delay_alone_is_not_undone() -> None:
    fixes, _, _ = _walk_east(lag_s=4.0, tau_s=0.0)
    kept, note = undo_receiver(fixes, _collection(4.0, 0.0), FRAME)
    assert kept is fixes
    assert note["undone"] is False and note["reason"].startswith("a plain delay is not undone")


@pytest.mark.parametrize("collection", [None, {}, _collection(0.0, 0.0, used=False), _collection(3.0, 0.0, used=False)])
def test_without_a_determined_lag_the_fixes_are_kept(collection: dict[str, object] | None) -> None:
    fixes, _, _ = _walk_east(lag_s=1.0, tau_s=12.0)
    kept, note = undo_receiver(fixes, collection, FRAME)
    assert kept is fixes
    assert note["undone"] is False and note["reason"] == "no receiver lag determined"


def test_an_unfiltering_that_amplifies_noise_is_refused() -> None:
    fixes, _, _ = _walk_east(lag_s=0.0, tau_s=25.0, noise_m=1.0)  # noise after the filter: × ~25 undone
    kept, note = undo_receiver(fixes, _collection(0.0, 25.0), FRAME)
    assert kept is fixes and note["undone"] is False
    assert "m/s (median)" in note["reason"] and float(note["reason"].split()[5]) > MAX_UNDONE_SPEED_MPS


def test_a_smoothing_receiver_no_longer_sets_the_step_scale(net) -> None:  # type: ignore[no-untyped-def]
    """A simulated walk (fusion PDR, GNSS for 60 s) whose receiver lags 1 s and low-passes with τ = 15 s:
    matched on its raw fixes the walker trails them; with the PDR's learned lag undone it is within metres."""
    from navpdr.sim import SimConfig, simulate

    sim = simulate(net, SimConfig(seed=3, length_m=700, gnss_until_s=60.0, pause_prob=0.0, gnss_smoothing_s=15.0,
                                  gnss_lag_s=1.0))  # fmt: skip
    res, _ = match_walk(sim.walk, net, MatchConfig(seed=0))
    raw, _ = match_walk(sim.walk, net, MatchConfig(seed=0).updated(gnss_undo_receiver=False))
    assert res.info["gnss_receiver"]["undone"] is True
    assert 10.0 <= res.info["gnss_receiver"]["smoothing_s"] <= 20.0
    assert raw.info["gnss_receiver"] == {"undone": False, "reason": "gnss_undo_receiver is off"}
    assert res.error_m is not None and raw.error_m is not None
    assert res.error_m["matched"]["p95"] < 5.0
    assert raw.error_m["matched"]["p95"] > 2 * res.error_m["matched"]["p95"]


def test_the_causal_undo_of_each_fix_is_exact_on_a_low_passed_straight() -> None:
    """:func:`unfilter_fix`, fix by fix from the previous recorded one (as the stream PDR gives the fixes out),
    gives a straight walk back exactly from the first-order low-pass y_k = y_{k−1} + (Δt/τ)(x_k − y_k) at any
    spacing; from the simulated receiver's 1 Hz filter (a = e^(−1/τ)) within half an epoch of walking."""
    tau = 12.0
    t = np.concatenate([[0.0], np.cumsum(np.tile([1.0, 1.0, 2.0, 0.5], 20))])  # irregular epochs, 90 s
    walked = np.where(t > 10.0, SPEED * (t - 10.0), 0.0)  # standing 10 s, then north-east
    x = np.stack([0.8 * walked, 0.6 * walked], axis=1)
    y = x.copy()
    for k in range(1, t.size):
        dt = t[k] - t[k - 1]
        y[k] = (tau * y[k - 1] + dt * x[k]) / (tau + dt)
    assert np.max(np.hypot(*(x - y).T)) > 0.9 * tau * SPEED  # the filtered fixes trail by ~τ at walking pace
    got = np.array([unfilter_fix((y[k, 0], y[k, 1]), t[k], (t[k - 1], y[k - 1, 0], y[k - 1, 1]), tau)
                    for k in range(1, t.size)])  # fmt: skip
    np.testing.assert_allclose(got, x[1:], atol=1e-9)
    fixes, true, t1 = _walk_east(lag_s=0.0, tau_s=tau)
    e = _east(fixes)
    undone = np.array([unfilter_fix((e[k], 0.0), t1[k], (t1[k - 1], e[k - 1], 0.0), tau)[0] for k in range(1, e.size)])
    assert np.max(np.abs(undone - true[1:])) < 0.5 * SPEED
    assert unfilter_fix((3.0, 4.0), 5.0, (5.0, 0.0, 0.0), tau) == (3.0, 4.0)  # no time between: as recorded

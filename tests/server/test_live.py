"""The live session without HTTP: replaying the same batches gives the same states (what a restart relies on)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .conftest import MAP

if TYPE_CHECKING:
    from navpdr.walk import Walk


def test_replay_is_deterministic(batches: list[bytes]) -> None:
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession, parse_batch

    net = WalkNetwork.load(MAP)
    parts = [parse_batch(b) for b in batches[:150]]  # through the GNSS loss at 60 s and the calibration's freeze
    states = []
    for _ in range(2):
        live = LiveSession("s", net, (34.9885643, 135.9661031))
        states.append([live.feed(seq, b) for seq, b in enumerate(parts)])
        assert live.pdr is not None and live.pdr.frozen and live.pdr.cal.fits >= 5
    assert states[0] == states[1]


def _same_walk(a: Walk, b: Walk) -> bool:
    """Every array bit for bit (NaN equal to NaN) and the metadata."""
    import numpy as np

    for g in ("acc", "gyro", "mag"):
        x, y = getattr(a, g), getattr(b, g)
        if (x is None) != (y is None):
            return False
        if x is not None and not (np.array_equal(x.t_s, y.t_s) and np.array_equal(x.xyz, y.xyz)):
            return False
    for g in ("gnss", "ref"):
        p, q = getattr(a, g), getattr(b, g)
        if (p is None) != (q is None):
            return False
        fields = ("t_s", "lat_deg", "lon_deg", "acc_m")
        if p is not None and not all(np.array_equal(getattr(p, k), getattr(q, k), equal_nan=True) for k in fields):
            return False
    sa, sb = a.ref_steps_t_s, b.ref_steps_t_s
    same_steps = (sa is None) == (sb is None) and (sa is None or sb is None or np.array_equal(sa, sb))
    return bool(same_steps and a.meta == b.meta)


def test_batch_parser_reads_the_same_rows_as_read_walk(batches: list[bytes]) -> None:
    """The in-memory batch parser gives exactly read_walk's walk (every array bit for bit, the metadata) on
    every batch of the shipped walk, and parse_batch takes that quick path for them."""
    from navpdr.server.live import _read_batch_file
    from navpdr.walk import walk_from_text

    for body in batches:
        quick = walk_from_text(body.decode())
        assert quick is not None
        assert _same_walk(quick, _read_batch_file(body))


def test_batch_parser_refuses_as_read_walk_does(batches: list[bytes]) -> None:
    """Malformed batches: parse_batch's message is read_walk's (through a file), word for word, whether the
    quick parser judged the batch itself or handed it on; odd but valid CSV (quotes, CRLF, spaces, short
    rows) reads the same rows both ways."""
    import pytest

    from navpdr.errors import WalkFormatError
    from navpdr.server.live import _read_batch_file, parse_batch
    from navpdr.walk import walk_from_text

    good = batches[5].decode()
    lines = good.split("\n")
    k = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    hdr, rows = lines[k], [r for r in lines[k + 1 :] if r]
    bad = [
        hdr + "\n",  # no data rows
        hdr.replace("ax", "bx") + "\n" + "\n".join(rows),  # unknown column
        hdr.replace(",ax", "") + "\n",  # missing column
        "\n".join([hdr, rows[1], rows[0], *rows[2:]]),  # time goes back
        "\n".join([hdr, rows[0].replace(rows[0].split(",")[1], "abc", 1), *rows[1:]]),  # non-numeric
        "\n".join([hdr, rows[0].replace(rows[0].split(",")[1], "nan", 1), *rows[1:]]),  # a written NaN
        "\n".join([hdr, rows[0].replace(rows[0].split(",")[1], "inf", 1), *rows[1:]]),  # inf
        "\n".join([hdr, rows[0].replace(rows[0].split(",")[1], "5000", 1), *rows[1:]]),  # beyond a phone's range
        "\n".join([hdr, ",".join(rows[0].split(",")[:2] + [""] + rows[0].split(",")[3:]), *rows[1:]]),  # part of acc
        "\n".join([hdr, rows[0] + ",1", *rows[1:]]),  # a row too long
        "\n".join([hdr, rows[0].replace(rows[0].split(",")[1], "1_0", 1), *rows[1:]]),  # Python-only number
    ]
    for text in bad:
        with pytest.raises(WalkFormatError) as slow:
            _read_batch_file(text.encode())
        with pytest.raises(WalkFormatError) as fast:
            parse_batch(text.encode())
        assert str(fast.value) == str(slow.value), text[:200]
    odd = [
        good.replace("\n", "\r\n"),
        "\n".join([hdr, *(r.replace(",", ", ") for r in rows)]),
        "\n".join([hdr, f'"{rows[0].split(",")[0]}",' + ",".join(rows[0].split(",")[1:]), *rows[1:]]),
        "\n".join([hdr, *rows, ""]) + "\n\n",
    ]
    for text in odd:
        assert _same_walk(parse_batch(text.encode()), _read_batch_file(text.encode()))
    assert walk_from_text(odd[2]) is None  # quotes: handed to read_walk


def test_a_stream_pdr_warning_reaches_the_session_state(batches: list[bytes]) -> None:
    """A warning of the stream PDR (a posture change whose walking offset was not determined) is in the
    session's state, beside the session's own warnings, and leaves once the PDR no longer raises it."""
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession, parse_batch

    net = WalkNetwork.load(MAP)
    live = LiveSession("s", net, (34.9885643, 135.9661031))
    for seq, body in enumerate(batches[:70]):
        live.feed(seq, parse_batch(body))
    assert live.pdr is not None and live.pdr.warnings == []
    before = live.state()["warnings"]
    note = "posture change at 65.0 s: its walking offset is not determined; the offset before, 20°, is used"
    live.pdr.posture.warnings.append(note)
    assert live.state()["warnings"] == [*before, note]
    live.pdr.posture.warnings.clear()
    assert live.state()["warnings"] == before


def test_a_smoothing_receiver_is_undone_live_and_the_past_rematched() -> None:
    """A simulated walk whose receiver low-passes with τ = 15 s (GNSS for 60 s): once the stream PDR judges the
    low-pass undone the session re-matches its past with the fixes undone, as often as the model changes, the
    same on a replay; with ``gnss_undo_receiver=false`` nothing is undone or re-matched."""
    from navpdr.matching import MatchConfig
    from navpdr.server.live import MAX_REMATCH_STEPS, LiveSession
    from navpdr.sim import SimConfig, simulate
    from tests.matching.nets import grid_network

    net = grid_network()
    sim = simulate(net, SimConfig(seed=3, length_m=700, gnss_until_s=60.0, pause_prob=0.0, gnss_smoothing_s=15.0,
                                  gnss_lag_s=1.0))  # fmt: skip
    w = sim.walk
    parts = [w.window(t, t + 1.0) for t in range(int(w.t_start_s), 100)]

    def replay(cfg: MatchConfig | None = None) -> tuple[LiveSession, list[dict[str, object]]]:
        live = LiveSession("s", net, config=cfg)
        return live, [live.feed(seq, b) for seq, b in enumerate(parts) if b.acc is not None and len(b.acc)]

    live, states = replay()
    assert live.pdr is not None and live.pdr.frozen
    note = live.pdr.to_json()["gnss_receiver"]
    assert note["undone"] is True and live.rematches
    last = live.rematches[-1]
    assert (last["delay_s"], last["smoothing_s"]) == (note["delay_s"], note["smoothing_s"])
    assert all(0 < r["steps"] <= MAX_REMATCH_STEPS for r in live.rematches)
    again, states_again = replay()
    assert states_again == states and again.rematches == live.rematches
    off, _ = replay(MatchConfig().updated(gnss_undo_receiver=False))
    assert off.pdr is not None and all(r["delay_s"] is None for r in off.rematches)  # for a step length only
    assert off.pdr.to_json()["gnss_receiver"]["reason"] == "undo_receiver is off"


def test_a_pause_of_the_phones_sensors_is_walked_on_and_warned() -> None:
    """Every sensor row gone for 8 s after GNSS loss (an app sent to the background): the session warns of it
    and, 5 and 15 s after it, is on the street and within 3 m of the same walk without the pause (before the
    stream PDR and the matcher knew of pauses: on another street, 19-23 m off)."""
    import math
    import tempfile
    from pathlib import Path

    from bench.sensor_gap import without_sensors
    from navpdr.geo import LocalFrame
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession, parse_batch
    from navpdr.server.replay import split_batches
    from navpdr.walk import read_walk, write_walk

    from .conftest import WALK

    net = WalkNetwork.load(MAP)
    walk = read_walk(WALK)

    def states(w: Walk) -> dict[int, dict[str, object]]:
        with tempfile.NamedTemporaryFile(suffix=".csv") as f:
            write_walk(w, f.name)
            text = Path(f.name).read_text(encoding="utf-8")
        live = LiveSession("s", net, None)
        out = {}
        for seq, body in enumerate(split_batches(text, 1.0)):
            st = live.feed(seq, parse_batch(body))
            out[round(st["t_s"])] = st
            if st["t_s"] > 176.0:
                break
        return out

    plain, paused = states(walk), states(without_sensors(walk, 150.0, 8.0))
    assert any(w.startswith("the phone's sensors paused for 8 s at 150 s") for w in paused[175]["warnings"])
    assert not any("sensors paused" in w for w in plain[175]["warnings"])
    for t in (165, 175):
        a, b = plain[t]["position"], paused[t]["position"]
        assert isinstance(a, dict) and isinstance(b, dict)
        e, n = LocalFrame(a["lat"], a["lon"]).to_enu(b["lat"], b["lon"])
        assert paused[t]["street"] == plain[t]["street"] and math.hypot(e, n) < 3.0


def test_the_step_scale_prior_is_centred_on_the_stream_pdrs_step_length() -> None:
    """A walker of 1.0-m steps, 1.4 times the stream PDR's given 0.7 m: once the PDR's step-length fit moves the
    matcher's step-scale prior by more than CENTRE_CHANGE the past is re-matched from that centre (the prior
    N(1, 0.1) left such walkers 4 spreads off: live sessions lost them); a walker of about 0.7-m steps is not
    re-matched."""
    import numpy as np
    import pytest

    from navpdr.server.live import CENTRE_CHANGE, LiveSession
    from navpdr.sim import SimConfig, simulate
    from tests.matching.nets import grid_network

    net = grid_network()

    def replay(step_l0_m: float) -> tuple[LiveSession, float, float]:
        sim = simulate(net, SimConfig(seed=4, length_m=500, gnss_until_s=60.0, pause_prob=0.0, step_l0_m=step_l0_m))
        w = sim.walk
        live = LiveSession("s", net)
        for seq, t in enumerate(range(int(w.t_start_s), int(w.t_end_s) + 1)):
            part = w.window(t, t + 1.0)
            if len(part.acc):
                live.feed(seq, part)
        t_true = np.array([s.t for s in sim.truth.steps])
        edge_true = np.array([s.edge for s in sim.truth.steps])
        assert live.last is not None
        right = edge_true[min(int(np.searchsorted(t_true, live.last.t_s)), t_true.size - 1)] == live.last.edge
        return live, float(np.mean([s.length_m for s in sim.truth.steps])), float(right)

    long_steps, true_m, right = replay(0.45)
    assert true_m > 0.95
    assert long_steps.pdr is not None
    centre = long_steps.pdr.cal.step_length_m / long_steps.pdr.cfg.default_step_length_m
    last = long_steps.rematches[-1]
    # the last re-match's centre is the fit's of then, within CENTRE_CHANGE of the last fit's
    assert last["delay_s"] is None and last["scale_centre"] == pytest.approx(centre, rel=CENTRE_CHANGE)
    assert abs(last["scale_centre"] - 1.0) > CENTRE_CHANGE and right == 1.0  # on the true edge at the end
    usual, true_m, _ = replay(0.2)
    assert usual.pdr is not None
    fitted = usual.pdr.cal.step_length_m / usual.pdr.cfg.default_step_length_m
    assert (abs(fitted - 1.0) > CENTRE_CHANGE) == bool(usual.rematches)


def test_the_step_length_centre_is_not_used_once_the_receiver_is_judged_to_low_pass() -> None:
    """Long steps (1.0 m) and a receiver that low-passes (τ = 15 s): the step-length fit is made on the fixes
    as recorded, which a low-pass makes 20-45 % off, so from the first judgement of a low-pass on no re-match
    takes a centre, and the centre stays off when the judgement lapses later (it did on stress walks)."""
    import math

    from navpdr.server.live import LiveSession
    from navpdr.sim import SimConfig, simulate
    from tests.matching.nets import grid_network

    net = grid_network()
    sim = simulate(net, SimConfig(seed=3, length_m=700, gnss_until_s=60.0, pause_prob=0.0, gnss_smoothing_s=15.0,
                                  gnss_lag_s=1.0, step_l0_m=0.45))  # fmt: skip
    w = sim.walk
    live = LiveSession("s", net)
    for seq, t in enumerate(range(int(w.t_start_s), 100)):
        part = w.window(t, t + 1.0)
        if len(part.acc):
            live.feed(seq, part)
    assert live.pdr is not None and live._low_pass_seen
    first = next(i for i, r in enumerate(live.rematches) if r["smoothing_s"])
    assert all(r["scale_centre"] is None for r in live.rematches[first:])
    assert math.isfinite(live.pdr.cal.step_length_m) and live._scale_centre() is None
    live.pdr.cal.receiver = {"delay_s": 0.0, "smoothing_s": 0.0, "undone": False, "reason": "no receiver lag"}
    assert live._scale_centre() is None  # the lapse does not bring the centre back


def test_the_state_gives_the_decisions_as_the_matcher_now_has_them(shared_data: Path) -> None:
    """An independent walk (kyoto-station-104) on which the live matcher changes its mind: at a crossroads its
    answers first took the walker right, then back (a u-turn) and left. Each answer's decisions are what was
    new then; the state's are the matcher's current ones (``MatchSession.result``'s): at the crossroads one
    decision, the true left. When the state appended every answer's it read right, u-turn, left there (live
    precision 80.1 against 91.0 % now over the 12 independent walks, ``python -m bench.live_independent``)."""
    import json
    from dataclasses import replace

    from bench.live_independent import Recorder
    from bench.live_set import feed_walk
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    folder = shared_data / "sim-independent"
    walk = replace(read_walk(folder / "kyoto-station-104.csv"), ref=None, ref_steps_t_s=None)
    truth = json.loads((folder / "kyoto-station-104.truth.json").read_text(encoding="utf-8"))
    live = Recorder("s", WalkNetwork.load(MAP.parent / "kyoto-station.graphml"))
    state = feed_walk(live, walk)
    assert live.match is not None
    final = state["decisions"]
    assert final == [d.to_json() for d in live.match.result().decisions]
    crossroads = 1133817890
    assert [d["turn"] for d in live.announced if d["node"] == crossroads] == ["right", "right", "u_turn", "left"]
    true_turn = next(d["turn"] for d in truth["decisions"] if d["node"] == crossroads)
    assert [d["turn"] for d in final if d["node"] == crossroads] == [true_turn] == ["left"]


def test_the_state_says_when_the_matcher_does_not_know(shared_data: Path) -> None:
    """The independent walk the live matcher loses (kyoto-station-102: 69 % of answers on the right edge) ends
    with the matcher's own doubt in the state's warnings, as ``navpdr match`` gives it offline: the share of
    steps its path leaves unexplained (over 12 independent walks live, the one under 80 % has it and none of
    the 11 others has an informative doubt, ``python -m bench.live_independent``)."""
    from dataclasses import replace

    from bench.live_set import feed_walk, informative
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession
    from navpdr.walk import read_walk

    walk = replace(read_walk(shared_data / "sim-independent" / "kyoto-station-102.csv"), ref=None, ref_steps_t_s=None)
    live = LiveSession("s", WalkNetwork.load(MAP.parent / "kyoto-station.graphml"))
    state = feed_walk(live, walk)
    assert live.match is not None
    doubts = live.doubts()
    assert informative(doubts) and set(doubts) <= set(state["warnings"])
    assert any(w.endswith("% of steps are not explained by the matched path") for w in doubts)
    assert state["warnings"][0] == "GNSS lost: the PDR calibration is frozen"  # the status first, then the doubts
    matcher = list(live.match.assessment().warnings)
    assert matcher and doubts[-len(matcher) :] == matcher  # the stream PDR's doubts (none here), then the matcher's


def test_the_matcher_starts_again_when_the_phones_forward_axis_is_first_learned_far_from_the_one_used() -> None:
    """Stress walk kyoto-station-011's first 75 s (held-out stress walk 11, seen here; the stress set's draws): a
    phone in a pocket, an undeclared figure-eight, GNSS low-passed (τ 19.5 s). Until the stream PDR first learns
    the forward axis from walking (a refit about 10 s into walking), its steps take the device's y axis, 90°
    off the pocket phone's walking axis: the headings were reversed and the matcher drifted 30 m off while
    GNSS was still good, and never came back (live 1.8 % on the right edge). The axis learned turns the heading
    by more than 3 heading-bias prior spreads (60°), so the matcher starts again at the latest good fix. That
    fix trails the walker as the low-pass does until the receiver is judged and the past re-matched (42 s); after
    GNSS loss the answers are within a few metres (before: 40 m off). The walk is now matched at 96.8 % (``python
    -m bench.live_set``)."""
    import math

    import numpy as np

    from navpdr.geo import LocalFrame
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import AXIS_RESTART_SIGMAS, LiveSession
    from navpdr.sim import SimConfig, simulate
    from navpdr.sim.magnetic import DisturbanceField

    net = WalkNetwork.load(MAP.parent / "kyoto-station.graphml")
    cfg = SimConfig(seed=20011, length_m=1000.0, attitude="pocket", gnss_until_s=60.0,
                    gyro_bias_dps=(-0.34, 0.1, -0.288), calibration_declared=False, calibration_s=6.05,
                    handling_start_s=3.43, handling_end_s=2.21, step_l0_m=0.2706, step_l1_m_per_hz=0.293,
                    gnss_lag_s=0.92, gnss_smoothing_s=19.53, mag_disturbance_scale=3.0,
                    gyro_scale_error=(0.0214, 0.0379, 0.0285))  # fmt: skip
    sim = simulate(net, cfg, field=DisturbanceField.for_network(net), map_name="kyoto-station")
    answers: list[tuple[float, float, float]] = []

    class Kept(LiveSession):
        def _answer(self, a, post=None):  # type: ignore[no-untyped-def]
            super()._answer(a, post)
            answers.append((a.t_s, a.lat_deg, a.lon_deg))

    live = Kept("s", net)
    for seq, t in enumerate(np.arange(sim.walk.t_start_s, 75.0)):
        live.feed(seq, sim.walk.window(float(t), float(t) + 1.0))
    assert len(live.restarts) == 1
    restart = live.restarts[0]
    assert 15.0 < restart["t_s"] < 30.0 and restart["axis_turn_deg"] > AXIS_RESTART_SIGMAS * 20.0
    truth = sim.truth
    t_true = np.array([s.t for s in truth.steps])
    frame = LocalFrame(*truth.frame_origin)
    late = [(t, la, lo) for t, la, lo in answers if t > 62.0]  # after GNSS loss (60 s)
    assert late
    e, n = frame.to_enu(np.array([a[1] for a in late]), np.array([a[2] for a in late]))
    k = np.clip(np.searchsorted(t_true, [a[0] for a in late]) - 1, 0, len(t_true) - 1)
    err = np.hypot(e - np.array([truth.steps[j].e for j in k]), n - np.array([truth.steps[j].n for j in k]))
    assert float(np.median(err)) < 5.0 and math.isfinite(float(err.max()))  # before: 41-44 m off

"""The matcher on hand-made grids with synthetic PDR tracks along known paths (see tests/matching/nets.py).

Tolerances: positions within a few metres once a turn has pinned the walk down (before it the along-street
position is only as good as the start accuracy and the step-scale prior); a 15° heading bias recovered
within 2°, a 15% step-length error within 3% (the scale is true/PDR length: 1/1.15 = 0.870).
"""

from __future__ import annotations

import json
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from navpdr.errors import ConfigError, MatchError
from navpdr.matching import MatchConfig, match_track
from navpdr.matching.match import run_filter
from navpdr.matching.online import match_track_online
from navpdr.matching.text import turn_by_turn
from navpdr.track import Track
from navpdr.walk import Positions
from tests.matching.nets import grid_network, node, position_error_m, walk_path


def streets(res) -> list[str]:  # type: ignore[no-untyped-def]
    out: list[str] = []
    for s in res.street:
        if not out or out[-1] != s:
            out.append(s)
    return out


def test_straight_walk_along_one_street(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(4, 1)])
    res = match_track(tr.track, net)
    assert streets(res) == ["row 1"]
    assert [(d.node, d.turn) for d in res.decisions] == [(node(1, 1), "straight"), (node(2, 1), "straight"),
                                                         (node(3, 1), "straight")]  # fmt: skip
    assert all(d.from_street == d.onto_street == "row 1" for d in res.decisions)
    # along a straight nothing fixes the step scale: the error stays within the scale prior (12 %)
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 0.12 * tr.track.distance_m
    assert res.path[0].from_node == node(0, 1) and res.path[-1].to_node == node(4, 1)


def _final_posterior_scale(net, track, cfg: MatchConfig) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    """The weighted mean of the final particles' step scale on the heaviest one's edge and direction (the
    posterior mean where the walk ends), and the spread of those particles' scales (standard deviation)."""
    hist, _g = run_filter(track, net, config=cfg)
    w = hist.weight[-1].astype(np.float64)
    best = int(np.argmax(w))
    on = (hist.edge[-1] == hist.edge[-1, best]) & (hist.dir[-1] == hist.dir[-1, best])
    scale = hist.scale[-1].astype(np.float64)
    mean = float(np.sum(w[on] * scale[on]) / np.sum(w[on]))
    sd = float(np.sqrt(np.sum(w[on] * (scale[on] - mean) ** 2) / np.sum(w[on])))
    hist.release()
    return mean, sd


@pytest.mark.parametrize("seed", [0, 1, 2, 7])
def test_the_mean_decode_reports_the_straight_walks_posterior_mean_scale(net, seed: int) -> None:  # type: ignore[no-untyped-def]
    # the walk ends at a T-junction: every hypothesis with a scale above 1 would have turned there, so the
    # posterior of the scale is the prior N(1, 0.1) cut at 1, mean 1 - 0.1 sqrt(2/pi) = 0.920 (one run: the
    # default prior's)
    tr = walk_path(net, [node(0, 1), node(4, 1)])
    one_run = MatchConfig(seed=seed).updated(min_runs=1, max_runs=1)
    mean = match_track(tr.track, net, config=one_run.updated(scale_estimate="mean"))
    posterior, spread = _final_posterior_scale(net, tr.track, one_run)
    assert spread > 0.04  # the particles spread over the cut prior: one draw can land far from its mean
    assert mean.scale == pytest.approx(0.92, abs=0.025)
    # the mean is over the particles on the lineage's edge at the middle of each of its stays, so those a
    # stretch ahead or behind fall out: within 0.03 of the whole final edge's mean
    assert mean.scale == pytest.approx(posterior, abs=0.03)
    err = position_error_m(net, mean.lat_deg, mean.lon_deg, tr)
    assert np.percentile(err, 95) < 0.12 * tr.track.distance_m
    if seed == 7:  # the default decode's ancestral family there: a draw 0.06 below the mean, the test's bound missed
        draw = match_track(tr.track, net, config=one_run)
        assert draw.scale < 0.88 < mean.scale
        assert np.percentile(position_error_m(net, draw.lat_deg, draw.lon_deg, tr), 95) > 0.12 * tr.track.distance_m


def test_l_turn(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    res = match_track(tr.track, net)
    assert streets(res) == ["col 1", "row 2"]
    turns = [(d.node, d.turn) for d in res.decisions]
    assert (node(1, 2), "right") in turns
    assert [t for _, t in turns if t != "straight"] == ["right"]
    right = next(d for d in res.decisions if d.turn == "right")
    assert right.angle_deg == pytest.approx(90.0, abs=1.0)
    assert right.from_street == "col 1" and right.onto_street == "row 2"
    assert right.confidence > 0.9
    # the turn pins the walk: around it the matched position is within a few metres
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    k = right.step
    assert np.max(err[k - 20 : k + 20]) < 3.0
    text = turn_by_turn(res, net)
    assert text[0] == "start on col 1 heading north"
    assert any("turn right onto row 2 heading east" in line for line in text)
    assert text[-1].endswith("arrive on row 2")


def early_gnss(net, tr, n: int = 80, acc_m: float = 4.0) -> Positions:  # type: ignore[no-untyped-def]
    """Exact fixes at the first ``n`` steps (GNSS while it is good, then lost), reported accuracy ``acc_m``."""
    lat, lon = net.to_latlon(tr.xy[:n])
    return Positions(tr.track.t_s[:n] - 0.01, lat, lon, np.full(n, acc_m))


def test_u_turn_at_an_intersection(net) -> None:  # type: ignore[no-untyped-def]
    # the first 56 m with GNSS fix the step scale, so "turned back at the node" is not confused with
    # "turned back a few metres before it"
    tr = walk_path(net, [node(0, 2), node(2, 2), node(0, 2)], scale_err=0.1)
    res = match_track(tr.track, net, early_gnss(net, tr))
    turns = [(d.node, d.turn) for d in res.decisions]
    assert (node(2, 2), "u_turn") in turns
    assert [t for _, t in turns if t != "straight"] == ["u_turn"]
    assert set(res.street) == {"row 2"}
    assert res.path[-1].to_node == node(0, 2)


def test_u_turn_mid_street(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 2), node(2, 2)], back_at=0.7)  # back 112 m from the start, past node (1, 2)
    res = match_track(tr.track, net)
    assert set(res.street) == {"row 2"}
    assert all(d.turn == "straight" and d.node == node(1, 2) for d in res.decisions)
    assert len(res.decisions) == 2  # passed (1, 2) out and back
    assert -1 in [p.to_node for p in res.path]  # the segment that ends turning back at no node


def test_a_pause_mid_block_changes_nothing_but_the_times(net) -> None:  # type: ignore[no-untyped-def]
    # the pause is 25 m past an intersection and 55 m before the next: no intersection explains it better
    base = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    paused = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], pause_at_step=150, pause_s=45.0)
    a, b = match_track(base.track, net), match_track(paused.track, net)
    np.testing.assert_allclose(a.lat_deg, b.lat_deg)
    assert [(d.node, d.turn) for d in a.decisions] == [(d.node, d.turn) for d in b.decisions]
    assert b.t_s[150] - b.t_s[149] == pytest.approx(45.0 + 0.55)


@pytest.mark.parametrize("online", [False, True])
def test_a_pause_at_a_crossing_pins_a_long_straight(online: bool) -> None:
    # 80 m north, a left-to-east turn, then 320 m straight past four side streets with a PDR 5 % long: past
    # the turn only the step scale places the walker. The walker stands 8 s at 319.2 m, just before the
    # intersection at 320 m (three blocks past the turn); that pause is the cue
    net = grid_network(nx_=7)
    path = [node(1, 0), node(1, 1), node(5, 1)]
    kw = {"scale_err": 0.05, "start_acc_m": 3.0}
    paused = walk_path(net, path, pause_at_step=456, pause_s=8.0, **kw)
    cue_off = MatchConfig().updated(pause_node_share=0.0)

    def match(track, config=None):  # type: ignore[no-untyped-def]
        if online:
            return match_track_online(track, net, config=config).result
        return match_track(track, net, config=config)

    with_cue, without = match(paused.track), match(paused.track, cue_off)
    err = position_error_m(net, with_cue.lat_deg, with_cue.lon_deg, paused)
    err_without = position_error_m(net, without.lat_deg, without.lon_deg, paused)
    # offline the whole walk is placed with hindsight; online the pause is known one step later
    assert err[455:].max() < (4.0 if online else 2.5)
    assert err_without[455] > 7.0 and err_without[-1] > 9.0
    if not online:
        assert with_cue.scale == pytest.approx(1 / 1.05, abs=0.01)
    # a walk without a pause: the cue changes nothing
    plain = walk_path(net, path, **kw)
    np.testing.assert_array_equal(match(plain.track).lat_deg, match(plain.track, cue_off).lat_deg)


def test_heading_bias_and_scale_are_recovered(net) -> None:  # type: ignore[no-untyped-def]
    path = [node(0, 0), node(2, 0), node(2, 2), node(4, 2), node(4, 4)]
    tr = walk_path(net, path, bias_deg=15.0, scale_err=0.15)
    res = match_track(tr.track, net)
    assert res.heading_bias_deg == pytest.approx(15.0, abs=2.0)
    assert res.scale == pytest.approx(1 / 1.15, abs=0.03)
    assert [d.turn for d in res.decisions if d.turn != "straight"] == ["left", "right", "left"]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 5.0
    # the raw PDR drifts far away: 15° of bias over 630 m
    raw = position_error_m(net, res.raw_lat_deg, res.raw_lon_deg, tr)
    assert raw[-1] > 100.0


def test_a_cadence_dependent_step_length_is_learned(net) -> None:  # type: ignore[no-untyped-def]
    # the walker alternates 1.5 and 2.1 Hz every 230 steps with ±10 % longer steps when faster, the PDR
    # reports one fixed length (the paper method); turns every 80 m pin the walk
    path = [node(0, 0), node(1, 0), node(1, 1), node(2, 1), node(2, 2), node(3, 2), node(3, 3), node(4, 3), node(4, 4)]
    tr = walk_path(net, path, cadence_hz=(1.5, 2.1, 230))
    res = match_track(tr.track, net)
    off = match_track(tr.track, net, config=MatchConfig().updated(gait_init_sigma=0.0, rough_gait=0.0))
    # true slope: 0.26 / (0.33 + 0.26 × 1.8) = 0.326 per Hz
    assert res.info["gait_slope_per_hz"] == pytest.approx(0.326, abs=0.05)
    assert off.info["gait_slope_per_hz"] is None
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    err_off = position_error_m(net, off.lat_deg, off.lon_deg, tr)
    assert np.percentile(err, 95) < 2.5 < 4.0 < np.percentile(err_off, 95)
    assert [d.turn for d in res.decisions if d.turn != "straight"] == ["left", "right"] * 3 + ["left"]


def test_a_step_length_far_off_is_found_by_the_wide_rerun(net) -> None:  # type: ignore[no-untyped-def]
    # the PDR's steps are 30 % short (true / PDR = 1.43, beyond the default prior's 1.35): the first run cannot
    # explain the turns, an odd re-run (a wider scale prior, MatchConfig.for_run) can, and its evidence wins;
    # legs of 3, 1, 1, 3 blocks, so no half-size copy of the path exists on the grid (a wide prior finds those)
    path = [node(0, 0), node(3, 0), node(3, 1), node(4, 1), node(4, 4)]
    tr = walk_path(net, path, scale_err=-0.3)
    res = match_track(tr.track, net)
    assert res.info["runs"] >= 2
    assert max(res.info["evidence_per_step"]) > res.info["evidence_per_step"][0] + 0.1
    assert res.scale == pytest.approx(1 / 0.7, abs=0.04)
    assert [d.turn for d in res.decisions if d.turn != "straight"] == ["left", "right", "left"]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 5.0
    wide, second = MatchConfig().for_run(1), MatchConfig().for_run(2)
    wm = wide.motion
    assert (wide.seed, wm.scale_min, wm.scale_max, wm.scale_init_sigma) == (1, 0.6, 1.7, 0.25)
    assert (second.seed, second.motion.scale_max) == (2, 1.35) and MatchConfig().for_run(0) == MatchConfig()


def test_the_best_of_min_runs_runs_is_kept(net) -> None:  # type: ignore[no-untyped-def]
    # min_runs runs always (their evidence differs by luck), the last of the highest evidence kept; with one
    # run a good walk is not run again, a walk the run cannot explain is (up to max_runs)
    tr = walk_path(net, [node(0, 1), node(2, 1), node(2, 3)], bias_deg=-6.0, scale_err=0.05).track
    cfg = MatchConfig().updated(n_particles=200)
    res = match_track(tr, net, config=cfg)
    ev = res.info["evidence_per_step"]
    assert cfg.runs.min_runs == 3 and res.info["runs"] == len(ev) == 3
    kept = res.info["run_kept"]
    assert ev[kept] == max(ev) and all(e < max(ev) for e in ev[kept + 1 :])  # the last of the highest
    hist, _g = run_filter(tr, net, None, cfg.for_run(kept))
    assert round(float(np.mean(hist.loglik[1:])), 4) == max(ev)
    assert match_track(tr, net, config=cfg.updated(min_runs=1)).info["runs"] == 1
    lost = cfg.updated(min_runs=1, max_runs=2, rerun_below_loglik=0.0)  # every run looks lost
    assert match_track(tr, net, config=lost).info["runs"] == 2
    assert match_track(tr, net, config=cfg.updated(max_runs=1)).info["runs"] == 1  # max_runs caps min_runs
    with pytest.raises(ConfigError, match="min_runs"):
        MatchConfig().updated(min_runs=0)


def test_a_start_20_m_off_the_truth(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], start_offset_m=(12.0, 16.0), start_acc_m=15.0)
    res = match_track(tr.track, net)
    assert streets(res)[-1] == "row 2"
    assert [(d.node, d.turn) for d in res.decisions if d.turn != "straight"] == [(node(1, 2), "right")]
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    k = next(d.step for d in res.decisions if d.turn == "right")
    assert np.max(err[k - 10 : k + 10]) < 4.0
    assert err[0] < 20.0


def test_gnss_fixes_pin_the_walk(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(4, 1)], scale_err=0.1)
    lat, lon = net.to_latlon(tr.xy[::2])
    gnss = Positions(tr.track.t_s[::2] - 0.01, lat, lon, np.full(lat.size, 4.0))
    res = match_track(tr.track, net, gnss)
    err = position_error_m(net, res.lat_deg, res.lon_deg, tr)
    assert np.percentile(err, 95) < 2.5
    assert res.scale == pytest.approx(1 / 1.1, abs=0.03)


def test_the_result_is_deterministic_and_serialisable(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)])
    a, b = match_track(tr.track, net), match_track(tr.track, net)
    np.testing.assert_array_equal(a.lat_deg, b.lat_deg)
    js = json.loads(json.dumps(a.to_json()))
    assert set(js) >= {"decisions", "path", "positions", "heading_bias_deg", "scale"}
    assert len(js["positions"]) == len(tr.track)
    assert set(js["decisions"][0]) == {"t", "step", "node", "lat", "lon", "turn", "angle_deg", "from_street",
                                       "onto_street", "confidence"}  # fmt: skip
    other = match_track(tr.track, net, config=MatchConfig(seed=7))
    assert [(d.node, d.turn) for d in other.decisions if d.turn != "straight"] == [(node(1, 2), "right")]


def test_a_walk_with_no_steps_is_refused(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(1, 1)])
    empty = Track.from_steps([], [], [], tr.track.frame)
    with pytest.raises(MatchError, match="no steps"):
        match_track(empty, net)


def test_a_map_far_from_the_walk_is_refused(net) -> None:  # type: ignore[no-untyped-def]
    from navpdr.geo import LocalFrame

    tr = walk_path(net, [node(0, 1), node(2, 1)])
    far = Track.from_steps(tr.track.t_s, tr.track.step_length_m, tr.track.heading_deg, LocalFrame(35.2, 136.1))
    with pytest.raises(MatchError, match=r"km from the nearest way of the map"):
        match_track(far, net)


def test_a_walk_leaving_the_map_is_refused(net) -> None:  # type: ignore[no-untyped-def]
    # walks 1.2 km due west from the grid's west edge: most of it far from any way
    tr = walk_path(net, [node(0, 1), node(1, 1)])
    n = 1700
    off = Track.from_steps(np.arange(1, n + 1) * 0.55, np.full(n, 0.7), np.full(n, 270.0), tr.track.frame)
    with pytest.raises(MatchError, match="leaves the map"):
        match_track(off, net)
    # and good GNSS fixes far off the map say the same
    lat, lon = net.to_latlon(np.column_stack([np.linspace(-300, -900, 50), np.full(50, 80.0)]))
    gnss = Positions(np.linspace(1.0, 100.0, 50), lat, lon, np.full(50, 5.0))
    with pytest.raises(MatchError, match="GNSS fixes"):
        match_track(tr.track, net, gnss)


def test_config_is_validated() -> None:
    with pytest.raises(ConfigError, match="n_particles"):
        MatchConfig().updated(n_particles=1)
    with pytest.raises(ConfigError, match="scale_min"):
        MatchConfig().updated(scale_min=1.2)
    with pytest.raises(ConfigError):
        MatchConfig().updated(heading_sigma_deg=float("nan"))
    with pytest.raises(ConfigError, match="gait_init_mean"):
        MatchConfig().updated(gait_init_mean=1.0)
    with pytest.raises(ConfigError, match="align_gait_sigma"):
        MatchConfig().updated(align_gait_sigma=0.0)
    with pytest.raises(ConfigError, match="pause_node_share"):
        MatchConfig().updated(pause_node_share=1.0)
    with pytest.raises(ConfigError, match="keep_share"):
        MatchConfig().updated(keep_share=1.5)
    with pytest.raises(ConfigError, match="spur_m"):
        MatchConfig().updated(spur_m=-1.0)
    with pytest.raises(ConfigError, match="scale_estimate"):
        MatchConfig().updated(scale_estimate="median")
    with pytest.raises(ConfigError, match="confidence_window_steps"):
        MatchConfig().updated(confidence_window_steps=0)
    with pytest.raises(ConfigError, match="align_pin_sigma_m"):
        MatchConfig().updated(align_pin_sigma_m=0.0)


def test_the_decoders_constants_are_config_fields() -> None:
    """The spur and bridge lengths, the start's settling distance, the session's keep share, the decision
    confidence's window and the alignment's pin spread: fields of their parts, with their old values."""
    cfg = MatchConfig()
    assert str(cfg.decoding) == (
        "decoding: spur_m=15.0, bridge_max_m=30.0, start_settle_m=5.0, keep_share=0.5, scale_estimate='draw', "
        "spur_head_tol_m=0.0"
    )
    assert cfg.runs.confidence_window_steps == 40 and cfg.alignment.align_pin_sigma_m == 0.6
    changed = cfg.updated(spur_m=20.0, confidence_window_steps=30)
    assert changed.decoding.spur_m == 20.0 and changed.runs.confidence_window_steps == 30
    assert MatchConfig.part_of("keep_share") == "decoding"
    with pytest.raises(ConfigError, match="pause_min_s"):
        MatchConfig().updated(pause_min_s=0.0)
    with pytest.raises(ConfigError, match="pause_sigma_m"):
        MatchConfig().updated(pause_sigma_m=0.0)


def test_overrides_by_name_are_typed_as_their_fields_and_refused_with_the_reason() -> None:
    """``navpdr match --config`` / the benchmarks' ``--config``: "key=value,…" read as each field's type."""
    cfg = MatchConfig().overridden(" n_particles=500, min_runs=1,scale_min=0.6 ,corner_radius_m=2,")
    assert cfg.particles.n_particles == 500 and cfg.runs.min_runs == 1
    assert cfg.motion.scale_min == 0.6 and cfg.corners.corner_radius_m == 2.0
    assert isinstance(cfg.corners.corner_radius_m, float) and MatchConfig().overridden("") == MatchConfig()
    from navpdr.matching.config import parse_overrides

    bools = [k for k, v in MatchConfig().flat().items() if isinstance(v, bool)]
    for name in bools[:1]:  # a bool field, if the config has one, takes true/false words only
        assert parse_overrides(f"{name}=Yes") == {name: True} and parse_overrides(f"{name}=0") == {name: False}
        with pytest.raises(ConfigError, match="true or false"):
            parse_overrides(f"{name}=maybe")
    with pytest.raises(ConfigError, match="not key=value"):
        parse_overrides("min_runs")
    with pytest.raises(ConfigError, match="no field 'bogus'"):
        parse_overrides("bogus=1")
    with pytest.raises(ConfigError, match="n_particles takes an integer, got 'many'"):
        parse_overrides("n_particles=many")
    with pytest.raises(ConfigError, match="at least 10"):
        MatchConfig().overridden("n_particles=1")


def test_config_is_in_parts_that_validate_and_print_themselves() -> None:
    from navpdr.matching.config import PARTS, Corners, Motion, Particles

    named = [name for names in PARTS.values() for name in names]
    assert len(named) == len(set(named))  # every field in exactly one part
    cfg = MatchConfig(seed=2, corners=Corners(corner_radius_m=1.5))
    parts = cfg.parts()
    assert list(parts) == list(PARTS) and parts["corners"].values() == {"corner_radius_m": 1.5}
    assert str(cfg).splitlines()[:1] == ["seed=2"] and "corners: corner_radius_m=1.5" in str(cfg).splitlines()
    assert replace(cfg, seed=3).seed == 3 and replace(cfg, seed=3).corners is cfg.corners  # plain frozen dataclasses
    # updated() changes named fields in their own parts and leaves the other parts as they were
    tweaked = cfg.updated(n_particles=500, scale_min=0.6, seed=5)
    assert tweaked.particles == Particles(n_particles=500) and tweaked.motion == Motion(scale_min=0.6)
    assert tweaked.seed == 5 and tweaked.corners is cfg.corners and tweaked.heading is cfg.heading
    flat = tweaked.flat()
    assert next(iter(flat)) == "seed" and flat["n_particles"] == 500 and len(flat) == len(named) + 1
    assert MatchConfig.part_of("gnss_floor") == "gnss" and MatchConfig.part_of("seed") == ""
    with pytest.raises(ConfigError, match="no field"):
        cfg.updated(no_such_field=1)
    with pytest.raises(ConfigError, match=r"\(motion\): need 0 < scale_min"):
        Motion(scale_min=1.1)  # a part validates itself, without a MatchConfig
    with pytest.raises(ConfigError, match=r"\(motion\): must be a Motion"):
        MatchConfig(motion=Particles())  # type: ignore[arg-type]
    # each part hands the kernels its own entries; together they are the whole KernelParams
    from navpdr.matching._kernels import KernelParams, params

    owned = [k for p in cfg.parts().values() for k in p.kernel()]
    assert len(owned) == len(set(owned))
    assert set(owned) | {"ess_min", "scale_lo", "scale_hi"} == set(KernelParams._fields)
    par = params(cfg.updated(heading_sigma_deg=10.0), 100, 0.8, 1.2)
    assert par.k_head == pytest.approx(1.0 / np.radians(10.0) ** 2) and par.ess_min == 50.0 and par.corner_r == 1.5
    with pytest.raises(ConfigError, match=r"\(gnss\): gnss_floor"):
        MatchConfig().updated(gnss_floor=0.0)
    with pytest.raises(ConfigError, match=r"\(heading\): need 0 < relock_lik"):
        MatchConfig().updated(relock_lik=1.5)


def _paused_walk() -> tuple[Any, Track, Any, int]:
    """80 m north, a right turn, 320 m east; 100 m past the turn the phone's sensors pause for 10 s and the 18
    steps (12.6 m) walked meanwhile are never counted: (network, the track the PDR saw, with the pause in its
    sensor_gaps_s, its truth, the first step after the pause)."""
    from tests.matching.nets import Truth

    net = grid_network(nx_=7)
    tr = walk_path(net, [node(1, 0), node(1, 1), node(5, 1)], start_acc_m=3.0)
    k0 = int(180.0 / 0.7)
    keep = np.ones(len(tr.track), dtype=bool)
    keep[k0 : k0 + 18] = False
    t = tr.track.t_s
    pause = (float(t[k0 - 1]) + 0.02, float(t[k0 + 18]) - 0.02)
    seen = Track.from_steps(t[keep], tr.track.step_length_m[keep], tr.track.heading_deg[keep], tr.track.frame,
                            0.0, 3.0, sensor_gaps_s=[pause])  # fmt: skip
    return net, seen, Truth(xy=tr.xy[keep], track=seen, nodes=tr.nodes), k0


@pytest.mark.parametrize("online", [False, True])
def test_the_walker_walks_on_over_a_pause_of_the_sensors(online: bool) -> None:
    # the walk of _paused_walk: known as a pause (Track.sensor_gaps_s) the walker walks on over it; not
    # known, the match stays those 12.6 m behind to the end
    net, seen, truth, k0 = _paused_walk()

    def error_after(track: Track) -> float:
        res = match_track_online(track, net).result if online else match_track(track, net)
        return float(np.median(position_error_m(net, res.lat_deg, res.lon_deg, truth)[k0:]))

    # past the turn only the step scale places the walker (2-3.5 m off before the pause); the pause adds the
    # spread of its unseen distance (unseen_walk_sd 50 %): median 6.6 m offline, 2.6 m online, against 17.4
    # and 15.8 m not known
    err, err_blind = error_after(seen), error_after(replace(seen, sensor_gaps_s=()))
    assert err < 8.0 and err_blind > err + 8.0


def test_the_hmm_walks_on_over_a_pause_of_the_sensors() -> None:
    # the walk of _paused_walk, as the particle filter above: the opt-in HMM adds the unseen walk to the step
    # after the pause, with its spread as three branches: median 3.0 m after it, against 12.8 m not known
    net, seen, truth, k0 = _paused_walk()
    hmm = MatchConfig().updated(method="hmm")

    def error_after(track: Track) -> float:
        res = match_track(track, net, config=hmm)
        return float(np.median(position_error_m(net, res.lat_deg, res.lon_deg, truth)[k0:]))

    err, err_blind = error_after(seen), error_after(replace(seen, sensor_gaps_s=()))
    assert err < 4.0 and err_blind > err + 8.0

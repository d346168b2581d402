"""The online matcher: same particles as offline, fixed lag, agreement with offline matching, bad input.

Agreement threshold: issue 8's 98 % of steps (per-step edge equal to the offline matcher's) on a simulated
walk; the grids of tests/matching/nets.py give synthetic PDR tracks with a heading bias and scale error.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from navpdr.errors import ConfigError, InputError
from navpdr.matching import MatchConfig, match_track
from navpdr.matching.graph import MatchGraph
from navpdr.matching.online import MatchSession, match_track_online
from navpdr.walk import Positions
from tests.conftest import ROOT
from tests.matching.nets import node, walk_path


def streets(res) -> list[str]:  # type: ignore[no-untyped-def]
    out: list[str] = []
    for x in res.street:
        if not out or out[-1] != x:
            out.append(x)
    return out


def session_for(net, track, **kw) -> MatchSession:  # type: ignore[no-untyped-def]
    return MatchSession(
        net, track.frame.lat0_deg, track.frame.lon0_deg, t0_s=track.t0_s, start_acc_m=track.start_acc_m, **kw
    )


def _feed_all(s: MatchSession, tr, gnss=None) -> None:  # type: ignore[no-untyped-def]
    """Push every step of ``tr`` (with the fixes of ``gnss`` at the steps they fall in) and finish."""
    fix_at = np.searchsorted(tr.t_s, gnss.t_s, side="left") if gnss is not None else np.zeros(0)
    for k in range(len(tr)):
        f = np.flatnonzero(fix_at == k)
        if f.size:
            i = int(f[-1])
            s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k], gnss.lat_deg[i], gnss.lon_deg[i], 4.0)
        else:
            s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k])
    s.finish()


def test_the_particles_are_those_of_the_offline_filter(net) -> None:  # type: ignore[no-untyped-def]
    """One run online and offline: the same particles step for step, so the same evidence and the same
    unexplained steps, with GNSS fixes for the first steps."""
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], bias_deg=8.0, scale_err=0.1).track
    lat_all, lon_all = tr.latlon()  # the PDR positions as "fixes": biased, but all the test needs is fixes
    gnss = Positions(tr.t_s[:30] - 0.01, lat_all[:30], lon_all[:30], np.full(30, 4.0))
    cfg = MatchConfig().updated(n_particles=300, min_runs=1, max_runs=1)
    s = session_for(net, tr, config=cfg)
    _feed_all(s, tr, gnss)
    online, offline = s.result(tr), match_track(tr, net, gnss, cfg)
    assert s.reported == len(tr)
    assert online.info["evidence_per_step"] == offline.info["evidence_per_step"]
    assert online.info["unexplained_steps"] == offline.info["unexplained_steps"]
    # a different seed gives other particles, so other evidence (the comparison can tell)
    other = match_track(tr, net, gnss, MatchConfig().updated(n_particles=300, min_runs=1, max_runs=1, seed=7))
    assert other.info["evidence_per_step"] != offline.info["evidence_per_step"]


def test_runs_side_by_side_are_the_offline_reruns_and_offline_s_choice_reports(net) -> None:  # type: ignore[no-untyped-def]
    """Run r of a session is offline's run r: the same evidence (mean log-likelihood per step); at the end the
    reporting run is the one ``match_track`` keeps (its re-run rule applied to the evidence), or with
    ``choose="best"`` the highest evidence."""
    tr = walk_path(net, [node(0, 1), node(2, 1), node(2, 3)], bias_deg=-6.0, scale_err=0.05).track
    # rerun_below_loglik 0: every run looks lost, so offline runs all three and keeps the best; -5: none does
    for threshold in (0.0, -5.0):
        cfg = MatchConfig().updated(n_particles=200, min_runs=1, max_runs=3, rerun_below_loglik=threshold)
        sessions = {c: session_for(net, tr, config=cfg, choose=c) for c in ("rerun", "best")}
        for s in sessions.values():
            _feed_all(s, tr)
        res = sessions["rerun"].result(tr)
        off = match_track(tr, net, None, cfg)
        every = match_track(tr, net, None, cfg.updated(min_runs=3)).info["evidence_per_step"]  # all three runs
        assert res.info["evidence_per_step"] == every
        assert off.info["evidence_per_step"] == every[: off.info["runs"]]
        assert off.info["runs"] == (3 if threshold == 0.0 else 1)
        assert res.info["run_reported_last"] == off.info["run_kept"]
        best = sessions["best"].result(tr).info["run_reported_last"]
        assert every[best] == max(every) and best == max(r for r, e in enumerate(every) if e == max(every))
        assert res.info["online"]["runs"] == 3
    # with the default min_runs (3) offline keeps the best of three, and so does a session running three
    cfg = MatchConfig().updated(n_particles=200, max_runs=3)
    s = session_for(net, tr, config=cfg)
    for k in range(len(tr)):
        s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k])
    s.finish()
    assert s.result(tr).info["run_reported_last"] == match_track(tr, net, None, cfg).info["run_kept"]
    # by default as many runs as max_runs allows within the particle budget per push, at least one
    assert session_for(net, tr, config=MatchConfig().updated(n_particles=600, max_runs=4)).runs == 4
    assert session_for(net, tr, config=MatchConfig().updated(n_particles=2000, max_runs=4)).runs == 3
    assert session_for(net, tr, config=MatchConfig().updated(n_particles=5000, max_runs=4)).runs == 1
    with pytest.raises(ConfigError):
        session_for(net, tr, runs=0)
    with pytest.raises(ConfigError):
        session_for(net, tr, choose="worst")


def test_each_step_is_answered_three_steps_later(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(3, 1)]).track
    s = session_for(net, tr)
    answered: list[int] = []
    for k in range(len(tr)):
        out = s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k])
        answered.extend(o.step for o in out)
        assert len(answered) == max(0, k + 1 - 3)  # pushed k + 1 steps: all but the last three answered
    rest = s.finish()
    assert [o.step for o in rest] == [len(tr) - 2, len(tr) - 1, len(tr)]
    assert answered + [o.step for o in rest] == list(range(1, len(tr) + 1))
    assert s.finish() == []


@pytest.mark.parametrize("lag", [0, 1, 2])
def test_a_shorter_lag_answers_sooner(net, lag: int) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(2, 1)]).track
    s = session_for(net, tr, lag_steps=lag)
    n = sum(len(s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k])) for k in range(10))
    assert n == 10 - lag
    assert s.smooth_lag == 0 and s.n_ahead == lag + 1


def test_l_turn_online_agrees_with_offline(net) -> None:  # type: ignore[no-untyped-def]
    """No GNSS, PDR steps 10 % short: before the turn nothing tells the scale, so online (no hindsight)
    may pass the nodes on the first street early or late by up to the scale prior's spread (σ of the scale
    prior × the distance walked, + 2 m); offline re-times them from the turn. Everywhere else they agree.
    (Steps 10 % *long* make the turn one block later reachable at the top of the scale prior, a genuinely
    ambiguous walk that one run in ~3 matches onto the wrong block — a matching accuracy question, not
    online vs offline.) One filter run online and offline: the same particles."""
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], bias_deg=10.0, scale_err=-0.1).track
    off = match_track(tr, net, None, MatchConfig().updated(min_runs=1, max_runs=1))
    replay = match_track_online(tr, net, runs=1)
    on, latency, cpu = replay.result, replay.latency_s, replay.cpu_s
    assert len(on) == len(off) == len(tr)
    assert latency.shape == cpu.shape == (len(tr),) and np.all(latency > 0) and np.all(cpu >= 0)
    assert streets(on) == streets(off) == ["col 1", "row 2"]
    bounds = np.array([p.step_from for p in off.path[1:]])  # steps where offline enters a new edge
    walked = np.cumsum(tr.step_length_m)
    spread = MatchConfig().motion.scale_init_sigma
    for k in np.flatnonzero(on.edge != off.edge):  # 0-based index of step k + 1
        near = int(np.min(np.abs(bounds - (k + 1))))
        assert near * 0.7 <= spread * walked[k] + 2.0, f"step {k + 1} disagrees {near} steps from a node"
    assert [(d.node, d.turn) for d in on.decisions if d.turn != "straight"] == [(node(1, 2), "right")]
    right = next(d for d in on.decisions if d.turn == "right")
    assert right.from_street == "col 1" and right.onto_street == "row 2"
    assert right.angle_deg == pytest.approx(90.0, abs=1.0)
    # the path is contiguous: each segment starts where the previous one ended
    assert all(a.to_node == b.from_node for a, b in zip(on.path[:-1], on.path[1:], strict=True))
    assert on.path[0].step_from == 0 and on.path[-1].step_to == len(tr)
    lat_ms = on.info["online"]["latency_ms"]
    assert 0 < lat_ms["p50"] <= lat_ms["p99"] <= lat_ms["max"]
    assert json.loads(json.dumps(on.to_json()))["info"]["online"]["lag_steps"] == 3


def test_answers_carry_street_position_and_turns(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)]).track
    s = session_for(net, tr)
    answers = [a for k in range(len(tr)) for a in s.push(tr.t_s[k], tr.step_length_m[k], tr.heading_deg[k])]
    answers += s.finish()
    turn = [a for a in answers if any(d.turn == "right" for d in a.decisions)]
    assert len(turn) == 1
    k = turn[0].step
    assert {a.street for a in answers[: k - 3]} == {"col 1"} and {a.street for a in answers[k + 3 :]} == {"row 2"}
    before = [a.heading_deg for a in answers[5 : k - 5]]
    after = [a.heading_deg for a in answers[k + 5 : -5]]
    assert np.allclose(before, 0.0, atol=1.0) and np.allclose(after, 90.0, atol=1.0)
    a = answers[k + 10]
    assert math.isfinite(a.lat_deg) and a.edge_nodes in {(node(1, 2), node(2, 2)), (node(2, 2), node(3, 2))}
    assert a.to_json()["decisions"] == []
    assert turn[0].to_json()["decisions"][0]["turn"] == "right"


def _choose_reference(g: MatchGraph, last: tuple[int, int], key: np.ndarray, w: np.ndarray) -> int:
    """The reporting rule as documented, over the keys present (np.unique), for :func:`reported_branch`."""
    from navpdr.matching._path import edge_head
    from navpdr.matching.config import Decoding

    keep_share = Decoding().keep_share

    uniq, inv = np.unique(key, return_inverse=True)
    mass = np.bincount(inv, weights=w)
    mode = int(uniq[int(np.argmax(mass))])
    pe, pd = last
    head = edge_head(g, pe, pd)
    ok = g.adj_edge[head] >= 0
    allowed = {pe * 2, pe * 2 + 1} | set((g.adj_edge[head][ok] * 2 + (g.adj_dir[head][ok] > 0)).tolist())
    if mode in allowed:
        return mode
    cont = [i for i, u in enumerate(uniq.tolist()) if u in allowed]
    if cont:
        i = max(cont, key=lambda i: (mass[i], -uniq[i]))
        if mass[i] >= keep_share * mass.max():
            return int(uniq[i])
    return mode


def test_the_reported_hypothesis_is_the_weight_mode_or_a_close_continuation(net) -> None:  # type: ignore[no-untyped-def]
    """The branch reported: the (edge, direction) holding the most weight, unless one continuing the last
    answer along the graph holds at least half as much; ties to the smaller key — on random weights over
    the last answer's edge, the edges at the node ahead and edges elsewhere, equal to a plain reference."""
    from navpdr.matching._path import edge_head
    from navpdr.matching.network import graph_of
    from navpdr.matching.online import reported_branch

    g = graph_of(net)
    pd = 1
    pe = next(e for e in range(g.n_edges) if g.degree[edge_head(g, e, pd)] >= 4)  # a last answer before a crossing
    head = edge_head(g, pe, pd)
    ahead = g.adj_edge[head][g.adj_edge[head] >= 0]
    far = np.setdiff1d(np.arange(g.n_edges), np.concatenate([ahead, [pe]]))[:4]
    pool = np.concatenate([[pe * 2, pe * 2 + 1], ahead * 2, ahead * 2 + 1, far * 2, far * 2 + 1])
    rng = np.random.default_rng(3)
    kinds = set()
    for trial in range(300):
        key = rng.choice(pool[rng.permutation(pool.size)[: rng.integers(1, 6)]], 200)
        w = rng.integers(1, 4, 200).astype(np.float64) if trial % 3 == 0 else rng.random(200)  # ties, or not
        w /= w.sum()
        got = reported_branch(g, (pe, pd), key.astype(np.int64), w, 0.5)
        assert got == _choose_reference(g, (pe, pd), key, w), trial
        mode_key = int(np.argmax(np.bincount(key, weights=w)))
        kinds.add("mode" if got == mode_key else "continuation")
    assert kinds == {"mode", "continuation"}  # both branches of the rule were exercised
    key = rng.choice(pool, 200)
    assert reported_branch(g, None, key, np.full(200, 1 / 200), 0.5) == int(
        np.argmax(np.bincount(key))
    )  # no answer yet


HIEIZAN = ROOT / "maps" / "hieizan.graphml"


@pytest.fixture(scope="module")
def hieizan_sim():  # type: ignore[no-untyped-def]
    if not HIEIZAN.exists():
        pytest.skip(f"{HIEIZAN} not built")
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.sim import SimConfig, simulate

    hz = WalkNetwork.load(HIEIZAN)
    return hz, simulate(hz, SimConfig(seed=5, length_m=600, gnss_until_s=60.0), map_name="hieizan")


def test_simulated_walk_online_agrees_with_offline(hieizan_sim) -> None:  # type: ignore[no-untyped-def]
    """A simulated ~600 m walk on a shipped map, paper PDR, GNSS lost after 60 s: >= 98 % agreement."""
    from navpdr.pdr import PdrConfig, run

    hz, sim = hieizan_sim
    tr = run(sim.walk, PdrConfig(method="paper")).track
    cfg = MatchConfig()
    off = match_track(tr, hz, sim.walk.gnss, cfg)
    on = match_track_online(tr, hz, sim.walk.gnss, cfg).result
    assert np.mean(on.edge == off.edge) >= 0.98
    assert [(d.node, d.turn) for d in on.decisions] == [(d.node, d.turn) for d in off.decisions]


def test_bad_input(net) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 1), node(2, 1)]).track
    with pytest.raises(ConfigError, match="lag"):
        session_for(net, tr, lag_steps=-1)
    with pytest.raises(ConfigError, match="step_scale_centre"):
        session_for(net, tr, step_scale_centre=0.0)
    s = session_for(net, tr)
    with pytest.raises(InputError, match="no steps"):
        s.finish()
    s.push(1.0, 0.7, 90.0)
    with pytest.raises(InputError, match="not after"):
        s.push(1.0, 0.7, 90.0)
    with pytest.raises(InputError, match="finite"):
        s.push(2.0, float("nan"), 90.0)
    with pytest.raises(InputError, match="no step has been answered"):
        s.result()
    s.finish()
    with pytest.raises(InputError, match="finished"):
        s.push(3.0, 0.7, 90.0)
    assert len(s.result()) == 1


def test_cli_match_online(cli, hieizan_sim, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from navpdr.walk import write_walk

    _hz, sim = hieizan_sim
    write_walk(sim.walk, tmp_path / "walk.csv")
    code, out, err = cli("match", tmp_path / "walk.csv", "--map", HIEIZAN, "--online")
    assert code == 0, err
    assert out.splitlines()[0].lstrip().startswith("0 m  start on ")
    assert "online, lag 3 steps: update latency p50" in out
    code, out, err = cli("match", tmp_path / "walk.csv", "--map", HIEIZAN, "--online", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["info"]["online"]["lag_steps"] == 3 and len(doc["positions"]) == doc["info"]["steps"]


def test_a_session_with_the_whole_walk_as_lag_decides_as_offline(net) -> None:  # type: ignore[no-untyped-def]
    """Offline matching is the session decoded with hindsight: one filter run (the same particles) and a
    lag covering the walk (every row answered at the end, from the final particles), and the session's
    decisions and path are offline's. (Where offline's alignment places a crossing, its step, and the row a
    decision's confidence is read at, differ by construction: offline re-times along the path.)"""
    cfg = MatchConfig().updated(n_particles=500, min_runs=1, max_runs=1)
    for nodes, bias in (
        ([node(0, 1), node(2, 1), node(2, 3), node(4, 3)], 6.0),
        ([node(1, 0), node(1, 2), node(3, 2)], -8.0),
    ):
        tr = walk_path(net, nodes, bias_deg=bias, scale_err=0.05).track
        s = session_for(net, tr, config=cfg, runs=1, lag_steps=len(tr))
        _feed_all(s, tr)
        on, off = s.result(tr), match_track(tr, net, None, cfg)

        def turns(res):  # type: ignore[no-untyped-def]
            return [(d.node, d.turn, d.angle_deg, d.from_street, d.onto_street) for d in res.decisions]

        assert len(off.decisions) >= len(nodes) - 2
        assert turns(on) == turns(off)
        assert [(p.edge, p.from_node, p.to_node) for p in on.path] == [
            (p.edge, p.from_node, p.to_node) for p in off.path
        ]


def test_a_whole_lag_session_places_steps_as_offline_does_without_its_alignment(net) -> None:  # type: ignore[no-untyped-def]
    """Per step, a session with the whole walk as lag answers from the final particles (each row: the mode of
    their ancestors' edge and direction, the mean offset of those on it); offline places each step along the
    kept lineage's path by its genealogical smoother, then re-places it by the path-constrained alignment,
    which needs the path beyond any fixed lag. Without the alignment (``align=False``) the two are the same
    posterior read two ways: on the first grid walk the same edge at every step, on both within 1.5 m
    (the smoother averages the ancestors' distance walked, the session their offset on the edge)."""
    cfg = MatchConfig().updated(n_particles=500, min_runs=1, max_runs=1)
    walks = (([node(0, 1), node(2, 1), node(2, 3), node(4, 3)], 6.0), ([node(1, 0), node(1, 2), node(3, 2)], -8.0))
    for i, (nodes, bias) in enumerate(walks):
        tr = walk_path(net, nodes, bias_deg=bias, scale_err=0.05).track
        s = session_for(net, tr, config=cfg, runs=1, lag_steps=len(tr))
        _feed_all(s, tr)
        on, unaligned = s.result(tr), match_track(tr, net, None, cfg.updated(align=False))
        same = on.edge == unaligned.edge
        assert same.all() if i == 0 else same.mean() >= 0.99
        xy_on, xy_off = net.from_latlon(on.lat_deg, on.lon_deg), net.from_latlon(unaligned.lat_deg, unaligned.lon_deg)
        apart = np.hypot(*(xy_on - xy_off).T)
        assert float(apart.max()) < 1.5


def _answer_numpy(g, h, w, rows_up, rj, last, keep_share):  # type: ignore[no-untyped-def]
    """The session's answer arithmetic in its numpy form (before it was compiled, i22o)."""
    from navpdr.matching.online import reported_branch

    anc = np.arange(w.size)
    for r in rows_up:
        anc = h.parent[r, anc].astype(np.int64)
    key = h.edge[rj, anc].astype(np.int64) * 2 + (h.dir[rj, anc] > 0)
    chosen = reported_branch(g, last, key, w, keep_share)
    best = int(anc[int(np.argmax(np.where(key == chosen, w, -1.0)))])
    e, d, via = int(h.edge[rj, best]), int(h.dir[rj, best]), int(h.via[rj, best])
    same = (h.edge[rj, anc] == e) & (h.dir[rj, anc] == d)
    return anc, same, np.where(same, w, 0.0), h.off_m[rj, anc], h.bias_deg[rj, anc], h.scale[rj, anc], best, e, d, via


def test_the_compiled_answer_is_the_numpy_one(net) -> None:  # type: ignore[no-untyped-def]
    """``_kernels.answer_row`` gives what the numpy form gives, value for value (ancestors, the branch reported,
    its heaviest particle, its edge's particles and their gathers), on random rings with ties, zero weights, no
    weight at all or NaNs, after no answer, the last answer's edge and an edge elsewhere."""
    from navpdr.matching import _kernels as K
    from navpdr.matching._path import edge_head
    from navpdr.matching.filter import History
    from navpdr.matching.network import graph_of

    g = graph_of(net)
    pe = next(e for e in range(g.n_edges) if g.degree[edge_head(g, e, 1)] >= 4)
    head = edge_head(g, pe, 1)
    near = np.concatenate([[pe], g.adj_edge[head][g.adj_edge[head] >= 0], [(pe + 7) % g.n_edges]])
    rng = np.random.default_rng(11)
    n_rows, n_p = 6, 300
    for trial in range(60):
        h = History.empty(n_rows, n_p)
        h.edge[:] = rng.choice(near, size=(n_rows, n_p))
        h.dir[:] = rng.choice([-1, 1], size=(n_rows, n_p))
        h.via[:] = rng.choice([-1, 3], size=(n_rows, n_p))
        h.parent[:] = rng.integers(0, n_p, size=(n_rows, n_p))
        for f in (h.off_m, h.bias_deg, h.scale, h.weight):
            f[:] = rng.normal(size=(n_rows, n_p)).astype(np.float32)
        w = rng.integers(0, 3, n_p).astype(np.float64) if trial % 3 == 0 else rng.random(n_p)
        w /= w.sum()
        if trial % 20 == 7:
            w[:] = 0.0  # no weight anywhere: the mode is the first key of all
        elif trial % 20 == 13:
            w[rng.integers(0, n_p, 3)] = np.nan  # NaN: the first key holding one
        rows_up = np.array([5, 4, 3][: trial % 4], dtype=np.int64)
        last = [None, (pe, 1), (pe, -1), (int(near[-1]), 1)][trial % 4]
        le, ld = last if last is not None else (-1, 0)
        got = K.answer_row(h.parent, h.edge, h.dir, h.via, h.off_m, h.bias_deg, h.scale, w, rows_up, 2,
                           g.adj_edge, g.adj_dir, g.edge_u, g.edge_v, le, ld, 0.5, 2 * g.n_edges)  # fmt: skip
        want = _answer_numpy(g, h, w, rows_up, 2, last, 0.5)
        for a, b in zip(got, want, strict=True):
            if isinstance(b, np.ndarray):
                assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), trial
            else:
                assert a == b, trial

"""The compiled particle filter: per-seed determinism, exact geometry vs MatchGraph, node crossings vs a numpy
reference of the same rule, particles on their edges, weights, GNSS pull; the kernel's random generator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navpdr.matching import MatchConfig
from navpdr.matching import _kernels as K
from navpdr.matching.filter import CadenceTracker, History, ParticleFilter, cadence_deviation_hz
from navpdr.matching.graph import MatchGraph
from tests.matching.nets import node, walk_path
from tests.matching.test_graph import curved_network


def run(g: MatchGraph, cfg: MatchConfig, track, start_xy, fixes=None) -> History:  # type: ignore[no-untyped-def]
    pf = ParticleFilter(g, cfg, start_xy, 5.0)
    hist = History.empty(len(track) + 1, cfg.particles.n_particles)
    pf.record(hist, 0, np.arange(cfg.particles.n_particles), 0.0)
    for k in range(len(track)):
        fix = (fixes or {}).get(k)
        if fix is not None:
            parent, ll = pf.step(float(track.step_length_m[k]), float(track.heading_deg[k]), 0.0, fix, 4.0)
        else:
            parent, ll = pf.step(float(track.step_length_m[k]), float(track.heading_deg[k]), 0.0)
        pf.record(hist, k + 1, parent, ll)
    return hist


def start_of(net, track) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.asarray(net.from_latlon([track.frame.lat0_deg], [track.frame.lon0_deg])[0])


# ------------------------------------------------------------------------------------------ random stream
def test_cadence_is_the_mean_of_the_last_walking_periods() -> None:
    c = CadenceTracker(ref_hz=1.8, window=4)
    assert c.push(10.0) == 0.0  # no period yet
    assert c.push(10.5) == pytest.approx(2.0 - 1.8)
    assert c.push(None) == 0.0  # no time: the model is off for that step, the state is kept
    assert c.push(11.0) == pytest.approx(0.2)
    assert c.push(30.0) == pytest.approx(0.2)  # a 19 s pause is no period
    for t in (30.625, 31.25, 31.875, 32.5):  # four periods of 0.625 s replace the 0.5 s ones
        got = c.push(t)
    assert got == pytest.approx(1.6 - 1.8)
    assert c.push(32.6) == pytest.approx(-0.2)  # a 0.1 s double detection is no period either


def test_the_cadence_series_is_the_tracker_s() -> None:
    rng = np.random.default_rng(2)
    periods = np.concatenate([rng.uniform(0.4, 0.7, 200), [5.0, 0.1], rng.uniform(0.45, 0.6, 50)])
    rng.shuffle(periods)
    t = np.cumsum(np.concatenate([[3.0], periods]))
    c = CadenceTracker(ref_hz=1.8, window=4)
    np.testing.assert_allclose(cadence_deviation_hz(t, 1.8, 4), [c.push(float(v)) for v in t], rtol=0, atol=1e-12)


def test_bulk_draws_continue_the_single_draw_stream() -> None:
    s1, s2 = K.seed_state(7), K.seed_state(7)
    one = K.draw(s1, 101, False)
    bulk = np.empty(101)
    K.fill_uniform(s2, bulk)
    assert np.array_equal(one, bulk) and np.array_equal(s1, s2)
    one = K.draw(s1, 333, True)
    bulk = np.empty(333)
    K.fill_normal(s2, bulk)
    assert np.array_equal(one, bulk) and np.array_equal(s1, s2)


def test_uniforms_and_normals_have_their_distributions() -> None:
    s = K.seed_state(1)
    u = K.draw(s, 200_000, False)
    z = np.empty(400_000)
    K.fill_normal(s, z)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert abs(u.mean() - 0.5) < 0.003 and abs(u.var() - 1 / 12) < 0.001
    assert abs(z.mean()) < 0.005 and abs(z.std() - 1.0) < 0.005
    # the normal's shape, not only its moments: central share, a ziggurat layer edge, and the tail beyond
    # the base layer (|z| > 3.44 is drawn by the tail method)
    assert abs(np.mean(np.abs(z) < 1.0) - 0.682689) < 0.003
    assert abs(np.mean(z > 2.0) - 0.0227501) < 0.001
    assert abs(np.mean(np.abs(z) > 3.442619855899) - 5.76e-4) < 1.5e-4
    assert not np.array_equal(K.draw(K.seed_state(1), 10, False), K.draw(K.seed_state(2), 10, False))


# -------------------------------------------------------------------------------------- exact geometry
@pytest.mark.parametrize("which", ["grid", "curved"])
def test_kernel_geometry_equals_the_match_graph(which: str, net) -> None:  # type: ignore[no-untyped-def]
    mg = MatchGraph.from_network(net if which == "grid" else curved_network())
    gf, gi, dims = K.pack_graph(mg)
    rng = np.random.default_rng(3)
    m = 3000
    e = rng.integers(0, mg.n_edges, m)
    off = rng.uniform(0.0, 1.0, m) * mg.edge_length_m[e]
    off[:200] = 0.0  # edge ends and exact vertex distances are where an off-by-one would show
    off[200:400] = mg.edge_length_m[e[200:400]]
    v = mg.edge_first_v[e[400:800]] + rng.integers(0, 1_000_000, 400) % mg.edge_nv[e[400:800]]
    off[400:800] = mg.cum_m[v] - mg.edge_base_m[e[400:800]]
    off = np.clip(off, 0.0, mg.edge_length_m[e])
    d = np.where(rng.random(m) < 0.5, 1, -1).astype(np.int64)
    assert np.array_equal(K.travel_bearing(gf, gi, dims, e, off, d), mg.travel_bearing(e, off, d))
    wild = off + rng.normal(0.0, 30.0, m)  # point() clips offsets first, as MatchGraph.point does
    assert np.array_equal(K.point(gf, gi, dims, e, wild), mg.point(e, wild))


def reference_crossings(mg: MatchGraph, cfg: MatchConfig, e, off, d, h, u01):  # type: ignore[no-untyped-def]
    """The node-exit rule written with numpy (the pre-kernel vectorised form), with the draws supplied."""
    e, off, d = e.copy(), off.copy(), d.copy()
    via = np.full(e.size, -1, dtype=np.int64)
    kt = 1.0 / math.radians(cfg.motion.turn_sigma_deg) ** 2
    length = mg.edge_length_m
    i = np.flatnonzero((off > length[e]) | (off < 0.0))
    hop = 0
    while i.size and hop < K.MAX_HOPS:
        node = np.where(d[i] > 0, mg.edge_v[e[i]], mg.edge_u[e[i]])
        rem = np.where(d[i] > 0, off[i] - length[e[i]], -off[i])
        cand, cdir = mg.adj_edge[node], mg.adj_dir[node]
        diff = mg.adj_bearing_deg[node] - h[i][:, None]
        agree = cfg.motion.turn_floor + np.exp(kt * (np.cos(np.radians(diff)) - 1.0))
        back = (cand == e[i][:, None]) & (cdir == -d[i][:, None])
        wt = np.where(cand >= 0, np.where(back, cfg.motion.uturn_prob, 1.0) * agree, 0.0)
        cum = np.cumsum(wt, axis=1)
        u = u01[i, hop] * cum[:, -1]
        slot = np.minimum((cum < u[:, None]).sum(axis=1), mg.adj_edge.shape[1] - 1)
        if cfg.corners.corner_radius_m > 0:  # the walker rounds the bend: r (2 tan(θ/2) − θ) further on the graph
            e_new = cand[np.arange(i.size), slot]
            arrive = mg.travel_bearing(e[i], np.where(d[i] > 0, length[e[i]], 0.0), d[i])
            turn = np.abs((mg.adj_bearing_deg[node, slot] - arrive + 180.0) % 360.0 - 180.0)
            t = np.radians(np.minimum(turn, K.CORNER_MAX_DEG))
            half = K.CORNER_HALF_SHARE * np.minimum(length[e[i]], length[e_new])
            with np.errstate(divide="ignore"):
                r = np.minimum(cfg.corners.corner_radius_m, half / np.tan(0.5 * t))
            rem = rem + np.where((turn > 0) & (turn <= K.CORNER_BACK_DEG), r * (2 * np.tan(0.5 * t) - t), 0.0)
        e[i], d[i] = cand[np.arange(i.size), slot], cdir[np.arange(i.size), slot]
        off[i] = np.where(d[i] > 0, rem, length[e[i]] - rem)
        via[i] = node
        i = i[(off[i] > length[e[i]]) | (off[i] < 0.0)]
        hop += 1
    return e, np.clip(off, 0.0, length[e]), d, via


@pytest.mark.parametrize("corner_m", [0.0, 4.0])
def test_node_crossings_follow_the_numpy_rule(g: MatchGraph, corner_m: float) -> None:
    cfg = MatchConfig().updated(corner_radius_m=corner_m)
    gf, gi, dims = K.pack_graph(g)
    par = K.params(cfg, 100, 0.75, 1.35)
    rng = np.random.default_rng(5)
    m = 4000
    e = rng.integers(0, g.n_edges, m)
    d = np.where(rng.random(m) < 0.5, 1, -1).astype(np.int64)
    off = rng.uniform(-200.0, 280.0, m)  # up to several edges past either end (80 m blocks)
    h = rng.uniform(0.0, 360.0, m)
    u01 = rng.random((m, K.MAX_HOPS))
    got = K.cross_with(gf, gi, dims, par, e, off, d, h, u01)
    ref = reference_crossings(g, cfg, e, off, d, h, u01)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    moved = (off < 0) | (off > g.edge_length_m[e])
    assert moved.sum() > 1000 and np.all(got[3][moved] >= 0) and np.all(got[3][~moved] == -1)
    if corner_m > 0:  # rounding moved some particles on past where the graph's corners leave them
        plain = K.cross_with(gf, gi, dims, K.params(MatchConfig(), 100, 0.75, 1.35), e, off, d, h, u01)
        assert np.any((got[0] != plain[0]) | (np.abs(got[1] - plain[1]) > 0.1))


@pytest.mark.parametrize(
    ("turn_deg", "radius_m", "half_m", "cut_m"),
    [
        (90.0, 1.0, 50.0, 2.0 - math.pi / 2),  # a right angle on a 1 m arc: 2 m of graph, π/2 m walked
        (-90.0, 1.0, 50.0, 2.0 - math.pi / 2),  # left or right alike
        (90.0, 2.0, 0.5, 0.5 * (2.0 - math.pi / 2)),  # a 1 m way between two corners: a 0.5 m arc at most
        (170.0, 2.0, 50.0, 0.0),  # a turn back: no rounding
        (150.0, 1.0, 50.0, 2.0 * math.sqrt(3.0) - 2.0 * math.pi / 3),  # a hairpin is rounded as 120°
        (0.0, 2.0, 50.0, 0.0),
        (90.0, 0.0, 50.0, 0.0),  # radius 0: the graph's corners as drawn
    ],
)
def test_corner_cut_is_the_tangent_minus_the_arc(turn_deg: float, radius_m: float, half_m: float, cut_m: float) -> None:
    assert K.corner_cut_m(turn_deg, radius_m, half_m) == pytest.approx(cut_m, abs=1e-12)


# ------------------------------------------------------------------------------------------ the filter
def test_same_seed_same_history_and_filters_do_not_share_a_stream(net, g) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)], bias_deg=5.0, scale_err=0.05).track
    xy = start_of(net, tr)
    cfg = MatchConfig().updated(n_particles=200)
    a = run(g, cfg, tr, xy)
    b = run(g, cfg, tr, xy)
    for name in ("edge", "off_m", "dir", "via", "bias_deg", "scale", "dist_m", "weight", "parent", "loglik"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # interleaved with a filter of another seed, step for step: still the same history
    p1 = ParticleFilter(g, cfg, xy, 5.0)
    p2 = ParticleFilter(g, MatchConfig().updated(n_particles=200, seed=1), xy, 5.0)
    for k in range(len(tr)):
        p1.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), 0.0)
        p2.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), 0.0)
    assert np.array_equal(p1.off.astype(np.float32), a.off_m[-1]) and np.array_equal(p1.edge, a.edge[-1])
    assert not np.array_equal(p2.off, p1.off)


def test_the_adaptive_count_is_small_on_a_street_full_at_junctions_and_deterministic(net, g) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 0), node(0, 2), node(2, 2)], bias_deg=6.0, scale_err=0.05).track
    cfg = MatchConfig().updated(n_particles=400, adapt_min=50)
    a, b = run(g, cfg, tr, start_of(net, tr)), run(g, cfg, tr, start_of(net, tr))
    for name in ("edge", "off_m", "dir", "via", "bias_deg", "scale", "dist_m", "weight", "parent", "loglik"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    # every particle whose ancestor sits within adapt_near_m of the node ahead is stepped with all of them
    pf = ParticleFilter(g, cfg, start_of(net, tr), 5.0)
    active = []
    for k in range(len(tr)):
        best = int(np.argmax(pf.weights))
        e0, d0 = pf.edge[best], pf.dir[best]
        on = (pf.edge == e0) & (pf.dir == d0) & (pf.weights > 0)
        ahead = np.where(d0 > 0, g.edge_length_m[e0] - pf.off, pf.off)[on]
        near = bool((ahead < cfg.particles.adapt_near_m).any())
        pf.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), 0.0)  # as run() steps
        active.append(pf.n_active)
        if near:
            assert pf.n_active == 400, k
        # the inactive columns weigh nothing and are nobody's ancestor
        assert pf.weights[pf.n_active :].sum() == 0.0 and np.all(pf._st[K.PARENT, pf.n_active :] == 0)
        assert pf.weights.sum() == pytest.approx(1.0, abs=1e-12)
    assert set(active) == {50, 400}  # the least count or all
    assert np.mean(np.asarray(active) == 50) > 0.5  # most of the walk is along a street
    assert np.array_equal(np.asarray(active) == 50, a.weight[1:, 50:].sum(axis=1) == 0)  # the history's rows
    # the walk is still followed: the best final particle on the last street, heading east
    assert net.edge_label[int(pf.edge[int(np.argmax(pf.weights))])] == "row 2"


def test_particles_stay_on_their_edges_and_weights_stay_normalised(net, g) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(0, 0), node(0, 3), node(3, 3), node(3, 1)], bias_deg=12.0, scale_err=-0.1).track
    cfg = MatchConfig().updated(n_particles=300)
    pf = ParticleFilter(g, cfg, start_of(net, tr), 5.0)
    resampled = 0
    for k in range(len(tr)):
        parent, ll = pf.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), float(tr.heading_deg[k]))
        assert np.all(pf.off >= 0.0) and np.all(pf.off <= g.edge_length_m[pf.edge])
        assert set(np.unique(pf.dir).tolist()) <= {-1, 1}
        assert pf.weights.sum() == pytest.approx(1.0, abs=1e-12) and np.all(pf.weights >= 0)
        assert math.isfinite(ll) and ll <= 0.0
        if not np.array_equal(parent, np.arange(cfg.particles.n_particles)):
            resampled += 1
            assert np.all(np.diff(parent) >= 0)  # systematic resampling keeps the order
            assert np.all((parent >= 0) & (parent < cfg.particles.n_particles))
    assert resampled > 10


def test_a_straight_walk_along_one_street_keeps_the_particles_on_it(net, g) -> None:  # type: ignore[no-untyped-def]
    # north along "col 2" from row 0 to row 4 (320 m, 4 edges), a small bias, no turn
    tr = walk_path(net, [node(2, 0), node(2, 4)], bias_deg=3.0).track
    pf = ParticleFilter(g, MatchConfig(), start_of(net, tr), 3.0)
    labels = list(net.edge_label)
    for k in range(len(tr)):
        pf.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), float(tr.heading_deg[k]))
        if k > 30:
            w = pf.weights
            on = np.array([labels[e] == "col 2" for e in pf.edge])
            north = np.abs(((pf.travel_bearing() + 180.0) % 360.0) - 180.0) < 1.0
            assert w[on & north].sum() > 0.9, f"step {k + 1}"
    # nothing on a straight street tells the step scale: its estimate stays within the prior (σ 0.2)
    assert abs(float(np.dot(pf.weights, pf.scale)) - 1.0) < 0.2


def test_a_gnss_fix_pulls_the_particles(net, g) -> None:  # type: ignore[no-untyped-def]
    tr = walk_path(net, [node(1, 0), node(1, 4)]).track
    xy = start_of(net, tr)
    cfg = MatchConfig().updated(start_sigma_m=40.0, init_radius_min_m=60.0)
    true_xy = net.node_xy[net.node_index(node(1, 0))]
    spread = []
    for with_fix in (False, True):
        pf = ParticleFilter(g, cfg, xy + np.array([30.0, 0.0]), 30.0)  # a poor start 30 m east of the truth
        for k in range(10):
            fix = true_xy + np.array([0.0, 0.7 * (k + 1)]) if with_fix else None
            pf.step(float(tr.step_length_m[k]), float(tr.heading_deg[k]), 0.0, fix, 4.0)
        p = pf.position()
        d = np.hypot(*(p - (true_xy + np.array([0.0, 7.0]))).T)
        spread.append(float(np.dot(pf.weights, d)))
    assert spread[1] < 8.0 < spread[0]


def test_the_slow_gnss_error_follows_a_gauss_markov_model(net, g) -> None:  # type: ignore[no-untyped-def]
    cfg = MatchConfig().updated(gnss_bias_share=0.8, gnss_bias_tau_s=50.0)
    pf = ParticleFilter(g, cfg, start_of(net, walk_path(net, [node(1, 0), node(1, 4)]).track), 5.0)
    # first fix (σ 4 m): prior P = 0.8·16, S = P + 0.2·16 = σ², gain 0.8, nothing to decay
    s1, k1, phi1 = pf._gnss_update(4.0, 10.0)
    assert (s1, k1, phi1) == pytest.approx((16.0, 0.8, 0.0))
    p1 = 0.2 * 12.8
    # 5 s later: P decays towards the stationary 12.8 m²
    phi = math.exp(-5.0 / 50.0)
    prior = phi**2 * p1 + (1 - phi**2) * 12.8
    s2, k2, phi2 = pf._gnss_update(4.0, 15.0)
    assert (s2, k2, phi2) == pytest.approx((prior + 3.2, prior / (prior + 3.2), phi))
    # without a time a fix is independent; with share 0 every fix is
    assert pf._gnss_update(4.0, None) == (16.0, 0.0, 0.0)
    start = start_of(net, walk_path(net, [node(1, 0)]).track)
    pf0 = ParticleFilter(g, MatchConfig().updated(gnss_bias_share=0.0), start, 5.0)
    assert pf0._gnss_update(4.0, 1.0) == pytest.approx((16.0, 0.0, 0.0))
    assert pf0._gnss_update(4.0, 2.0) == pytest.approx((16.0, 0.0, math.exp(-1.0 / 60.0)))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_steady_gnss_error_is_not_followed_fix_after_fix(net, g, seed: int) -> None:  # type: ignore[no-untyped-def]
    # north along col 1; every fix is 8 m ahead of the truth (one slow error, as a multipath offset is)
    tr = walk_path(net, [node(1, 0), node(1, 4)])
    xy0 = start_of(net, tr.track)
    err = []
    for share in (0.0, 0.8):
        pf = ParticleFilter(g, MatchConfig().updated(seed=seed, gnss_bias_share=share), xy0, 5.0)
        for k in range(60):
            fix = tr.xy[k] + np.array([0.0, 8.0])
            pf.step(float(tr.track.step_length_m[k]), float(tr.track.heading_deg[k]), 0.0, fix, 4.0,
                    t_s=float(tr.track.t_s[k]))  # fmt: skip
        along = pf.position()[:, 1] - tr.xy[59, 1]
        err.append(float(np.dot(pf.weights, along)))
    assert err[0] > 7.0  # independent fixes: the particles sit on the fixes (8 m)
    # the slow error is learned: after the first fix (which alone pulls 8·5²/(5² + 4²) ≈ 4.9 m) the fixes'
    # agreement adds little (5.3-6.5 m over seeds 0-7, 7.5-9.1 m with independent fixes)
    assert err[1] < min(6.8, err[0] - 1.0)


def test_pooled_histories_give_the_same_history(net) -> None:  # type: ignore[no-untyped-def]
    from navpdr.matching import match_track
    from navpdr.matching.filter import _pool, clear_history_pool
    from navpdr.matching.match import run_filter

    clear_history_pool()
    short = walk_path(net, [node(1, 0), node(1, 2), node(3, 2)]).track
    long = walk_path(net, [node(0, 0), node(2, 0), node(2, 2), node(4, 2)], bias_deg=10.0).track
    fresh, _g = run_filter(long, net)  # buffers new
    fresh_edge, fresh_off = fresh.edge.copy(), fresh.off_m.copy()
    fresh.release()
    assert len(_pool()) == 1
    run_filter(short, net)[0].release()  # reuses them: stale rows beyond the short walk's
    again, _g = run_filter(long, net)
    np.testing.assert_array_equal(again.edge, fresh_edge)
    np.testing.assert_array_equal(again.off_m, fresh_off)
    clear_history_pool()
    match_track(long, net)  # offline matching keeps pruned rows (navpdr.matching.history), never pooled ones
    assert len(_pool()) == 0
    hist = History.empty(3, 4, pooled=True)
    assert hist.edge.shape == (3, 4) and hist.via.dtype == np.int32
    clear_history_pool()
    assert History.empty(2, 3, pooled=True).via.tolist() == [[-1, -1, -1], [-1, -1, -1]]


def test_exit_share_kernel_equals_the_numpy_loop() -> None:
    from navpdr.matching._path import exit_share

    rng = np.random.default_rng(3)
    rows, n_p = 30, 50
    hist = History.empty(rows, n_p)
    hist.via[:] = rng.choice([-1, -1, -1, 4, 7], size=(rows, n_p))
    hist.edge[:] = rng.integers(0, 5, size=(rows, n_p))
    hist.parent[:] = rng.integers(0, n_p, size=(rows, n_p))
    hist.weight[:] = rng.random((rows, n_p)).astype(np.float32)

    def reference(rows_down: list[int], weight_row: int, node: int, onto: int) -> float:
        p = np.arange(n_p)
        passed = np.zeros(n_p, dtype=bool)
        took = np.zeros(n_p, dtype=bool)
        for rk in rows_down:
            at = hist.via[rk, p] == node
            took |= at & ~passed & (hist.edge[rk, p] == onto)
            passed |= at
            p = hist.parent[rk, p].astype(np.int64)
        w = hist.weight[weight_row].astype(np.float64)
        return float(w[took].sum() / w[passed].sum())

    for top, node_, onto in ((29, 4, 2), (20, 7, 0), (10, 4, 4)):
        down = list(range(top, top - 10, -1))
        assert exit_share(hist, down, top, node_, onto) == pytest.approx(reference(down, top, node_, onto), rel=1e-12)
    assert exit_share(hist, [5], 5, 99, 0) == 0.0  # nobody passed node 99


def test_segment_search_equals_searchsorted_on_long_edges() -> None:
    rng = np.random.default_rng(5)
    cum = np.concatenate([[0.0], np.cumsum(rng.choice([0.0, 0.5, 2.0], size=300))])  # repeats: zero-length segments
    base = np.array([0.0, 100.0])
    fv1 = np.array([1, 150], dtype=np.int64)  # first vertex + 1
    ls1 = np.array([120, 300], dtype=np.int64)  # last segment's first vertex + 1
    for e in (0, 1):
        for off in np.concatenate([rng.uniform(-5.0, 400.0, 300), cum[:60] - base[e]]):
            j, g = K._seg1(cum, base, fv1, ls1, e, float(off))
            want = int(np.clip(np.searchsorted(cum, base[e] + off, side="right"), fv1[e], ls1[e]))
            assert (j, g) == (want, base[e] + off)

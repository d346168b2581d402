"""Path-constrained alignment (navpdr.matching.align) and the lineage path it runs on (match.lineage_path).

Tolerances: the posterior mean arc is continuous, so "exact" turn steps mean the first step placed past the
node is the true one; along straights the placement is within a few grid cells (0.25 m) of scale × walked.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from navpdr.matching.align import AlignParams, PathLine, align, intersection_arcs_m, walked_arc_knots
from navpdr.matching.config import MatchConfig
from navpdr.matching.graph import MatchGraph
from navpdr.matching.match import lineage_path
from navpdr.matching.pauses import pause_likelihood

#: The alignment as the tests exercise it: the matcher's model without slips (a path walked exactly), no leash
#: and no pause cue unless a test asks for them.
PARAMS = AlignParams.from_config(MatchConfig().updated(align_slip=0.0, align_guide_sigma_m=0.0, pause_node_share=0.0))


def l_graph() -> MatchGraph:
    """Nodes (0, 0), (100, 0), (100, 100), (100, −50) m; edge 0 east, edge 1 north, edge 2 south of node 1."""
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [100.0, -50.0]])
    u, v = np.array([0, 1, 1]), np.array([1, 2, 3])
    return MatchGraph.from_polylines(xy, u, v, [xy[[a, b]] for a, b in zip(u, v, strict=True)])


def steps_along(path_m: list[tuple[float, float]], step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """True arc (m) and heading (degrees) of steps of ``step_m`` along legs of (length m, bearing deg)."""
    total = sum(length for length, _ in path_m)
    arc = np.arange(1, int(total / step_m) + 1) * step_m
    ends = np.cumsum([length for length, _ in path_m])
    leg = np.minimum(np.searchsorted(ends, arc - 1e-9), len(path_m) - 1)
    return arc, np.array([path_m[i][1] for i in leg])


def test_a_straight_walk_is_placed_at_scale_times_walked() -> None:
    g = l_graph()
    path = PathLine.from_stays([0], [1], [0.0], [100.0])
    arc_true, heading = steps_along([(100.0, 90.0)], 0.7)
    k = arc_true.size
    for scale in (1.0, 1.1):
        pdr_len = np.full(k, 0.7 / scale)  # a PDR that under-reads by the scale
        arc = align(g, path, pdr_len, heading, np.zeros(k), np.full(k, scale), 0.0, 0.3, PARAMS)
        assert np.all(np.diff(arc) >= 0)
        np.testing.assert_allclose(arc[1:], np.minimum(arc_true, 100.0), atol=0.5)


def test_an_l_turn_with_a_scale_error_recovers_the_turn_step() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    arc_true, heading = steps_along([(100.0, 90.0), (100.0, 0.0)], 0.7)
    k = arc_true.size
    rng = np.random.default_rng(3)
    heading = heading + rng.normal(0.0, 3.0, k)
    pdr_len = np.full(k, 0.7 * 1.15)  # the PDR over-reads by 15 %; the filter's scale is 2 % off the truth
    arc = align(g, path, pdr_len, heading, np.zeros(k), np.full(k, 1.02 / 1.15), 0.0, 5.0, PARAMS)
    assert np.all(np.diff(arc) >= 0)
    turn_true = int(np.searchsorted(arc_true, 100.0)) + 1  # row of the first step past the node
    assert int(np.searchsorted(arc, 100.0)) == turn_true
    # the turn pins the walk: at the turn the placement is right, before it the scale error spreads
    assert abs(arc[turn_true] - arc_true[turn_true - 1]) < 1.0


def three_legs() -> tuple[MatchGraph, PathLine]:
    """200 m east, 200 m north, 200 m east: two turns that pin the walk."""
    g = MatchGraph.from_polylines(
        np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 200.0], [400.0, 200.0]]),
        np.array([0, 1, 2]),
        np.array([1, 2, 3]),
        [np.array([[0.0, 0.0], [200.0, 0.0]]), np.array([[200.0, 0.0], [200.0, 200.0]]),
         np.array([[200.0, 200.0], [400.0, 200.0]])],
    )  # fmt: skip
    return g, PathLine.from_stays([0, 1, 2], [1, 1, 1], [0.0, 0.0, 0.0], [200.0, 200.0, 200.0])


def gait_walk(gamma: float, fast_from_m: float) -> tuple[np.ndarray, ...]:
    """Steps along :func:`three_legs` whose true length is 0.7 (1 + γ x) m, x the cadence deviation: 0 Hz,
    then +0.2 Hz from ``fast_from_m``; the PDR reads 0.7 / 0.9 m for every step (true scale 0.9 at x = 0).
    Returns (true arc m, heading deg, PDR length m, x Hz)."""
    legs = [(200.0, 90.0), (200.0, 0.0), (200.0, 90.0)]
    arc, x = [0.0], []
    while arc[-1] < 600.0:
        x.append(0.2 if arc[-1] >= fast_from_m else 0.0)
        arc.append(arc[-1] + 0.7 * (1.0 + gamma * x[-1]))
    arc_true = np.minimum(np.array(arc[1:]), 600.0)
    ends = np.cumsum([length for length, _ in legs])
    heading = np.array([legs[i][1] for i in np.minimum(np.searchsorted(ends, arc_true - 1e-9), 2)])
    return arc_true, heading, np.full(arc_true.size, 0.7 / 0.9), np.array(x)


def test_the_refit_pass_learns_the_scale_from_the_pins_and_follows_cadence_past_the_last() -> None:
    g, path = three_legs()
    arc_true, heading, pdr_len, x = gait_walk(0.3, 420.0)
    k = arc_true.size
    given = np.full(k, 0.9 * 1.03)  # the filter's scale: 3 % off, blind to cadence
    # the filter's own placement, the leash: right up to the last turn (the turns pin it), then drifting
    last = int(np.searchsorted(arc_true, 400.0))
    guide = np.concatenate([[0.0], arc_true])
    guide[last + 2 :] = arc_true[last] + np.cumsum(given[last + 1 :] * pdr_len[last + 1 :])
    args = (g, path, pdr_len, heading, np.zeros(k), given, 0.0, 3.0)
    kw = {"guide_arc_m": guide, "cadence_dev_hz": x}
    leash = replace(PARAMS, guide_sigma_m=10.0)
    one = align(*args, leash, **kw)
    known = align(*args, replace(leash, refit=True, gait_prior=(0.3, 0.05)), **kw)
    blind = align(*args, replace(leash, refit=True, gait_prior=(0.0, 0.05)), **kw)
    err1, err_known, err_blind = (np.abs(a[1:] - arc_true) for a in (one, known, blind))
    end = arc_true > 420.0  # past the last turn, where only the scale places the steps
    # first pass: 3 % too long at x = 0, 3 % too short once the cadence rose 0.2 Hz -> 4.4 m at the end. The
    # pins between the turns give s = 0.9 and the prior γ: the refit with the right gait slope ends within 0.5 m
    assert err1[end].max() > 3.5
    assert err_known[end].max() < 0.5
    # with a wrong gait-slope prior the refit is only as good as it: s = 0.9 without the 6 % rise, ~10 m short
    assert 8.0 < err_blind[end].max() < 12.0
    for err in (err_known, err_blind):
        assert err[~end].max() < 1.5  # between the pins nothing changes


def test_the_refit_pass_needs_two_pins() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    _, heading = steps_along([(80.0, 90.0), (100.0, 0.0)], 0.7)  # from 20 m in: only the turn pins the walk
    k = heading.size
    args = (g, path, np.full(k, 0.7), heading, np.zeros(k), np.full(k, 1.05), 20.0, 5.0)
    np.testing.assert_array_equal(
        align(*args, replace(PARAMS, refit=True, gait_prior=(0.3, 0.1))), align(*args, PARAMS)
    )


def test_a_u_turn_mid_edge_is_placed_at_the_turn() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 0], [1, -1], [0.0, 60.0], [60.0, 0.0])
    assert path.total_m == pytest.approx(120.0)
    arc_true, heading = steps_along([(60.0, 90.0), (60.0, 270.0)], 0.7)
    k = arc_true.size
    arc = align(g, path, np.full(k, 0.7 * 0.9), heading, np.zeros(k), np.full(k, 1 / 0.9), 0.0, 5.0, PARAMS)
    back = int(np.searchsorted(arc_true, 60.0)) + 1
    assert int(np.searchsorted(arc, 60.0)) == back
    at = path.locate(g, arc)
    edge, direction, off = at.edge, at.dir, at.offset_m
    assert set(edge.tolist()) == {0} and direction[-1] == -1 and off[-1] < 1.0


def test_lineage_path_joins_a_flip_then_cross_and_cuts_the_wiggle() -> None:
    g = l_graph()
    # 100 rows along edge 0, onto edge 1 at node 1, a step back over node 1 (flip, then the filter's turn
    # at the node onto edge 1 again) and on along edge 1
    e = [0] * 100 + [1] * 52
    d = [1] * 152
    off = list(np.arange(100.0)) + [0.5, 1.0, 0.2] + list(1.2 + np.arange(49.0))
    via = [-1] * 100 + [1, -1, 1] + [-1] * 49
    walked = lineage_path(None, g, np.array(e), np.array(d), np.array(off), np.array(via))
    path, crossings, arc = walked.line, walked.crossings, walked.arc_m
    assert path.edge.tolist() == [0, 1] and path.dir.tolist() == [1, 1]
    assert crossings == [(100, 1, 0, 1, 1, 1)]
    assert np.all(np.diff(arc) >= 0)
    assert arc[-1] == pytest.approx(100.0 + off[-1])
    assert arc[50] == pytest.approx(50.0)


def test_a_long_walk_coarsens_the_grid_and_stays_placed(monkeypatch: pytest.MonkeyPatch) -> None:
    import navpdr.matching.align as align_mod

    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    arc_true, heading = steps_along([(100.0, 90.0), (100.0, 0.0)], 0.7)
    k = arc_true.size
    args = (g, path, np.full(k, 0.7), heading, np.zeros(k), np.ones(k), 0.0, 3.0)
    monkeypatch.setattr(align_mod, "MAX_CELLS", 100 * (k + 1))  # 100 cells: a 2 m grid instead of 0.25 m
    arc = align(*args, PARAMS)
    assert np.all(np.diff(arc) >= 0)
    assert np.abs(arc[1:] - arc_true).max() < 2 * 2.0 + 0.5  # within two cells of the coarse grid
    assert abs(int(np.searchsorted(arc, 100.0)) - (int(np.searchsorted(arc_true, 100.0)) + 1)) <= 1


def t_graph() -> MatchGraph:
    """Nodes (0, 0), (100, 0), (200, 0), (100, 50), (300, 0) m: a street east with a side street north at
    100 m (node 1, degree 3) and a bend-free joint at 200 m (node 2, degree 2)."""
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [200.0, 0.0], [100.0, 50.0], [300.0, 0.0]])
    u, v = np.array([0, 1, 1, 2]), np.array([1, 2, 3, 4])
    return MatchGraph.from_polylines(xy, u, v, [xy[[a, b]] for a, b in zip(u, v, strict=True)])


def test_intersection_arcs_are_the_nodes_of_degree_three_passed() -> None:
    g = t_graph()
    east = PathLine.from_stays([0, 1, 3], [1, 1, 1], [20.0, 0.0, 0.0], [100.0, 100.0, 100.0])
    np.testing.assert_allclose(intersection_arcs_m(g, east), [80.0])  # node 2 (degree 2) is no intersection
    # walked back west from 250 m: the same node at 150 m along this path
    west = PathLine.from_stays([3, 1, 0], [-1, -1, -1], [50.0, 100.0, 100.0], [0.0, 0.0, 10.0])
    np.testing.assert_allclose(intersection_arcs_m(g, west), [150.0])
    # a stay that ends mid-edge (a turn back) adds no node
    back = PathLine.from_stays([0, 0], [1, -1], [10.0, 90.0], [90.0, 10.0])
    assert intersection_arcs_m(g, back).size == 0


def test_a_pause_at_the_side_street_places_a_walk_whose_start_is_uncertain() -> None:
    # a straight walk east from 30 m: the headings say nothing about where along it. The start's prior is
    # 12 m off (σ 10 m); the walker stood still after step 99, at 99.3 m, just before the side street
    g = t_graph()
    path = PathLine.from_stays([0, 1, 3], [1, 1, 1], [0.0, 0.0, 0.0], [100.0, 100.0, 100.0])
    arc_true, heading = steps_along([(170.0, 90.0)], 0.7)
    arc_true += 30.0
    k = arc_true.size
    paused = np.zeros(k, dtype=bool)
    paused[98] = True
    args = (g, path, np.full(k, 0.7), heading, np.zeros(k), np.ones(k), 42.0, 10.0)

    def worst(share: float, row: np.ndarray = paused) -> float:
        cue = replace(PARAMS, pause=(1.0, 3.0, share))
        return float(np.abs(align(*args, cue, pause_row=row)[1:] - arc_true).max())

    assert worst(0.0) == pytest.approx(12.0, abs=0.1)  # cue off: the start's error stays
    # a walker who stops mostly at crossings is pinned; the default even odds of a pause elsewhere leave
    # part of the posterior on the start's prior (a mixture): the error still drops by more than half
    assert worst(0.9) < 2.0
    assert worst(0.5) < 0.5 * worst(0.0)
    # a pause mid-block (at 44 m) is far from any node: the cue changes nothing
    mid = np.zeros(k, dtype=bool)
    mid[20] = True
    cue = replace(PARAMS, pause=(1.0, 3.0, 0.5))
    np.testing.assert_allclose(align(*args, cue, pause_row=mid), align(*args, PARAMS), atol=0.05)


# --- the compiled forward–backward against references of the same model (every emission term) ---


def _emissions(
    s: np.ndarray, bearing: np.ndarray, xy: np.ndarray, want: np.ndarray, kappa: float, floor: float,
    fix: tuple[np.ndarray, np.ndarray, np.ndarray], gnss_floor: float, guide: np.ndarray, guide_sig: float,
    pause_lik: np.ndarray, pause_row: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(K, n) likelihood of each cell at each step: heading, leash, GNSS, pause (as align's docstring states)."""
    e = floor + (1 - floor) * np.exp(kappa * (np.cos(bearing[None, :] - want[:, None]) - 1.0))
    if guide_sig > 0:
        e *= floor + np.exp(-0.5 * ((s[None, :] - guide[:, None]) / guide_sig) ** 2)
    fx, fy, fs = fix
    for k in np.flatnonzero(np.isfinite(fs)):
        d2 = (xy[:, 0] - fx[k]) ** 2 + (xy[:, 1] - fy[k]) ** 2
        e[k] *= gnss_floor + np.exp(-0.5 * d2 / fs[k] ** 2)
    e[pause_row] *= pause_lik
    return e


def _dense_fb(
    s: np.ndarray, emis: np.ndarray, kern: np.ndarray, alpha0: np.ndarray
) -> tuple[np.ndarray, np.ndarray, float]:
    """Textbook forward–backward over every cell (moves past the last cell stay there): posterior mean and
    second moment of the arc (metres) per row, and the evidence (log)."""
    n, k_steps = s.size, emis.shape[0]
    trans = np.zeros((k_steps, n, n))
    for k in range(k_steps):
        for j, w in enumerate(kern[k]):
            np.add.at(trans[k], (np.arange(n), np.minimum(np.arange(n) + j, n - 1)), w)
    fwd = np.zeros((k_steps + 1, n))
    fwd[0] = alpha0 / alpha0.sum()
    evidence = 0.0
    for k in range(k_steps):
        p = (fwd[k] @ trans[k]) * emis[k]
        evidence += math.log(p.sum())
        fwd[k + 1] = p / p.sum()
    beta = np.ones(n)
    mean, sq = np.zeros(k_steps + 1), np.zeros(k_steps + 1)
    for k in range(k_steps, -1, -1):
        post = fwd[k] * beta / (fwd[k] * beta).sum()
        mean[k], sq[k] = post @ s, post @ (s * s)
        if k:
            beta = trans[k - 1] @ (emis[k - 1] * beta)
            beta /= beta.max()
    return mean, sq, evidence


def _banded_scalar_fb(
    s: np.ndarray, emis: np.ndarray, kern: np.ndarray, alpha0: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """The banded recursion cell by cell, as written before the compiled kernel was rearranged for speed
    (scatter each band cell's moves in turn; bands cut at ``eps`` of a row's peak): mean and second moment."""
    n, k_steps, w_len = s.size, emis.shape[0], kern.shape[1]
    a, b = 0, n
    mx = alpha0.max()
    while a < n - 1 and alpha0[a] < eps * mx:
        a += 1
    while b > a + 1 and alpha0[b - 1] < eps * mx:
        b -= 1
    rows = [(a, b, [float(x) / float(sum(alpha0[a:b])) for x in alpha0[a:b]])]
    for k in range(1, k_steps + 1):
        a, b, p = rows[-1]
        c_hi = min(b + w_len - 1, n)
        pred = [0.0] * n
        for i in range(a, b):
            for j in range(w_len):
                if kern[k - 1, j] > 0.0 and p[i - a] != 0.0:
                    pred[min(i + j, n - 1)] += float(kern[k - 1, j]) * p[i - a]
        for i in range(a, c_hi):
            pred[i] *= float(emis[k - 1, i])
        tot, mx = sum(pred[a:c_hi]), max(pred[a:c_hi])
        na, nb = a, c_hi
        while na < nb - 1 and pred[na] < eps * mx:
            na += 1
        while nb > na + 1 and pred[nb - 1] < eps * mx:
            nb -= 1
        rows.append((na, nb, [x * (1.0 / tot) for x in pred[na:nb]]))
    mean, sq = np.zeros(k_steps + 1), np.zeros(k_steps + 1)
    beta = [1.0] * n
    for k in range(k_steps, -1, -1):
        a, b, p = rows[k]
        post = [p[i - a] * beta[i] for i in range(a, b)]
        mean[k] = sum(q * float(s[i]) for q, i in zip(post, range(a, b), strict=True)) / sum(post)
        sq[k] = sum(q * float(s[i]) ** 2 for q, i in zip(post, range(a, b), strict=True)) / sum(post)
        if k:
            pa, pb, _ = rows[k - 1]
            nxt = [0.0] * n
            for i in range(pa, pb):
                for j in range(w_len):
                    t = min(i + j, n - 1)
                    if kern[k - 1, j] > 0.0 and a <= t < b:
                        nxt[i] += float(kern[k - 1, j]) * float(emis[k - 1, t]) * beta[t]
            top = max(nxt[pa:pb])
            beta = [x / top for x in nxt]
    return mean, sq


def _curved_l(n: int, grid_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cells of a path north, then a quarter circle (a new bearing every cell), then east: arc (m), bearing
    (radians from north), east/north (m)."""
    s = np.arange(n) * grid_m
    bend0, bend1 = s[-1] * 0.4, s[-1] * 0.55
    bearing = np.clip((s - bend0) / (bend1 - bend0), 0.0, 1.0) * (math.pi / 2)
    step = np.diff(s, prepend=0.0)
    return s, bearing, np.column_stack([np.cumsum(step * np.sin(bearing)), np.cumsum(step * np.cos(bearing))])


@pytest.mark.parametrize("case", ["guide_gnss_to_the_end", "a_far_mode_that_wins_later"])
def test_the_compiled_forward_backward_equals_dense_and_banded_references(case: str) -> None:
    from navpdr.matching._align_kernel import BAND_EPS, forward_backward, move_kernels

    grid, n = 0.5, 160
    s, bearing, xy = _curved_l(n, grid)
    gh_z, gh_w = np.polynomial.hermite_e.hermegauss(9)
    gh_w = gh_w / gh_w.sum()
    kappa = 1.0 / math.radians(14.0) ** 2
    if case == "guide_gnss_to_the_end":
        # 10 % short steps walked past the end of the path: moves are absorbed in its last cell
        k_steps = 130
        true_arc = np.minimum(np.cumsum(np.full(k_steps, 0.7 * 0.9)), s[-1])
        alpha0 = np.exp(-0.5 * (s / 3.0) ** 2) + 1e-300
        fix_steps = [5, 40]
        guide = true_arc + 4.0
        guide_sig = 10.0
        pause_at = [60]  # stood still after step 60, near a node 2 m past where the steps put it
    else:
        # a start mode 1e-20 as likely as the main one (far beyond a 1e-14 beam) that a GNSS fix later proves
        k_steps = 50
        true_arc = 30.0 + np.cumsum(np.full(k_steps, 0.7))
        alpha0 = np.exp(-0.5 * ((s - 5.0) / 1.0) ** 2) + 1e-20 * np.exp(-0.5 * ((s - 30.0) / 1.0) ** 2) + 1e-300
        fix_steps = [45]
        guide = np.zeros(k_steps)
        guide_sig = 0.0
        pause_at = []
    idx = np.minimum(np.searchsorted(s, true_arc), n - 1)
    want = bearing[idx] + np.random.default_rng(1).normal(0.0, math.radians(3.0), k_steps)
    mu = np.full(k_steps, 0.7)
    kern = move_kernels(mu, np.hypot(0.05 * mu, 0.05), grid, 0.02, gh_z, gh_w)
    fx, fy, fs = np.zeros(k_steps), np.zeros(k_steps), np.full(k_steps, np.nan)
    for k in fix_steps:
        fx[k], fy[k], fs[k] = xy[idx[k], 0], xy[idx[k], 1], 1.5
    pause_row = np.zeros(k_steps, np.bool_)
    pause_row[pause_at] = True
    pause_lik = pause_likelihood(s, true_arc[pause_at] + 2.0, 0.0, 3.0, 0.5)
    alpha0 = alpha0 / alpha0.sum()
    mean, sq, evidence = forward_backward(
        s, np.cos(bearing), np.sin(bearing), xy, want, kern, alpha0, kappa, 0.02, fx, fy, fs, 1e-3, guide, guide_sig,
        pause_lik, pause_row,
    )  # fmt: skip
    emis = _emissions(s, bearing, xy, want, kappa, 0.02, (fx, fy, fs), 1e-3, guide, guide_sig, pause_lik, pause_row)
    ref_mean, ref_sq, ref_ev = _dense_fb(s, emis, kern, alpha0)
    np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-9)
    np.testing.assert_allclose(sq, ref_sq, rtol=1e-12, atol=1e-9)
    assert evidence == pytest.approx(ref_ev, rel=1e-12)
    band_mean, band_sq = _banded_scalar_fb(s, emis, kern, alpha0, BAND_EPS)
    np.testing.assert_allclose(mean, band_mean, rtol=0, atol=1e-12)  # the same sums, reordered only for speed
    np.testing.assert_allclose(sq, band_sq, rtol=1e-14, atol=1e-12)
    # what each case is about: the walk's end is placed at the path's end, the far mode wins
    if case == "guide_gnss_to_the_end":
        assert mean[-1] > s[-1] - 1.0
    else:
        assert abs(mean[-1] - true_arc[-1]) < 1.0 and abs(mean[0] - 30.0) < 1.0
        narrow, _ = _banded_scalar_fb(s, emis, kern, alpha0, 1e-14)  # a 1e-14 beam loses it: starts 25 m off
        assert abs(narrow[0] - 30.0) > 15.0


def rounded_l_walk(radius_m: float, step_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps of ``step_m`` metres of a walker who takes the L graph's corner (east 100 m, then north) on an
    arc of ``radius_m``: the graph arc s (metres) of each step's nearest path point, its heading (degrees)
    and its length (metres)."""
    straight = 100.0 - radius_m
    arc_len = 0.5 * math.pi * radius_m
    w = np.arange(1, int((2 * straight + arc_len) / step_m) + 1) * step_m
    on_arc = (w > straight) & (w < straight + arc_len)
    phi = np.clip((w - straight) / radius_m, 0.0, 0.5 * math.pi)  # turned so far, radians
    heading = np.where(w <= straight, 90.0, np.where(on_arc, 90.0 - np.degrees(phi), 0.0))
    cut = radius_m * (2.0 - 0.5 * math.pi)
    # on the arc the nearest path point: the first leg up to its middle, then the second
    x = straight + radius_m * np.sin(phi)
    y = radius_m * (1.0 - np.cos(phi))
    s_arc = np.where(phi <= 0.25 * math.pi, np.minimum(x, 100.0), 100.0 + y)
    s = np.where(w <= straight, w, np.where(on_arc, s_arc, w + cut))
    return s, heading, np.full(w.size, step_m)


def test_walked_arc_knots_take_the_cut_off_across_each_bend() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    s_k, w_k = walked_arc_knots(g, path, 3.0)  # type: ignore[misc]
    np.testing.assert_allclose(s_k, [0.0, 97.0, 103.0, 200.0], atol=1e-9)
    cut = 3.0 * (2 - math.pi / 2)
    np.testing.assert_allclose(w_k, [0.0, 97.0, 103.0 - cut, 200.0 - cut], atol=1e-9)
    assert walked_arc_knots(g, path, 0.0) is None
    straight = PathLine.from_stays([0], [1], [0.0], [100.0])
    assert walked_arc_knots(g, straight, 3.0) is None


def test_a_rounded_corner_is_placed_where_the_walker_is() -> None:
    g = l_graph()
    path = PathLine.from_stays([0, 1], [1, 1], [0.0, 0.0], [100.0, 100.0])
    s_true, heading, length = rounded_l_walk(3.0, 0.7)
    k = s_true.size
    after = (s_true > 110.0) & (s_true < 190.0)
    err = {}
    for r in (0.0, 3.0):
        arc = align(g, path, length, heading, np.zeros(k), np.ones(k), 0.0, 0.3, replace(PARAMS, corner_radius_m=r))
        assert np.all(np.diff(arc) >= 0)
        err[r] = float(np.mean(np.abs(arc[1:][after] - s_true[after])))
    # the graph's corner is 1.29 m longer than the walk: as drawn, the steps after it come out about half
    # of that behind (the heading turn pins the node); rounded, where the walker is
    assert err[0.0] > 0.4
    assert err[3.0] < 0.15


def test_the_refit_counts_the_walk_unseen_over_a_sensor_pause() -> None:
    """Pins 40 and 60 rows apart with 7 m walked unseen between them (a sensor pause before step 50): the
    refit's scale is 1 when the unseen walk is counted (with its spread), 1.09 when it is not."""
    from navpdr.matching.align import _refitted

    k = 100
    length = np.full(k, 0.7)
    unseen = np.zeros(k)
    unseen[49] = 7.0
    mean = np.concatenate([[0.0], np.cumsum(length + unseen)])  # rows 0..K: the true walked distance
    std = np.full(k + 1, 0.5)
    pins = np.array([10, 40, 60, 90])
    args = (np.ones(k), np.zeros(k), (0.0, 0.01), pins, 0.0)
    counted = _refitted(mean, std, length + unseen, *args, 0.5 * unseen)
    blind = _refitted(mean, std, length, *args)
    assert counted is not None and blind is not None
    assert counted[0] == pytest.approx(1.0, abs=1e-6) and counted[-1] == pytest.approx(1.0, abs=1e-6)
    assert blind[0] > 1.05

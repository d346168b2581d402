"""The pruned filter history (navpdr.matching.history): it decodes exactly as the full history of the same run,
and what it keeps is the reachable ancestry (bounded: far fewer entries than steps × particles)."""

from __future__ import annotations

import numpy as np
import pytest

from navpdr.matching import MatchConfig
from navpdr.matching import history as H
from navpdr.matching.core import FilterRun
from navpdr.matching.match import _decision_confidence, extract, filter_start, offline_inputs
from navpdr.matching.network import graph_of
from tests.matching.nets import grid_network, node, walk_path

#: A loop of the grid with eight turns: 3 × 4 × 80 m / 0.7 m ≈ 1 370 steps (many compactions and checkpoints).
LOOP = [node(0, 0), node(3, 0), node(3, 1), node(0, 1), node(0, 2), node(3, 2), node(3, 4), node(0, 4), node(0, 3)]


@pytest.fixture(scope="module", params=[0, 60], ids=["all-particles", "adaptive-count"])
def runs(request):  # type: ignore[no-untyped-def]
    net = grid_network()
    tr = walk_path(net, LOOP, bias_deg=8.0, scale_err=0.04).track
    cfg = MatchConfig().updated(n_particles=300, adapt_min=request.param)
    g = graph_of(net)
    start = filter_start(tr, net, cfg)
    inputs = offline_inputs(tr, net, None, cfg)
    full = FilterRun(g, cfg, start, len(inputs) + 1, pooled=False)
    for s in inputs:
        full.step(s)
    pruned = H.PrunedRun(g, cfg, start, inputs).run()
    return net, tr, g, cfg, full, pruned


@pytest.mark.parametrize("scale_estimate", ["draw", "mean"])
def test_pruned_run_decodes_exactly_as_the_full_history(runs, scale_estimate: str) -> None:  # type: ignore[no-untyped-def]
    net, tr, g, cfg, full, pruned = runs
    assert pruned.hist.first_w > 10 * H.COMPACT_EVERY  # most rows live in the compact store
    assert pruned.evidence == full.evidence
    decode = cfg.updated(scale_estimate=scale_estimate)  # the decode only: the runs' filter is the same
    a = extract(tr, net, full.hist, g, decode)
    b = extract(tr, net, pruned, g, decode)
    for name in ("lat_deg", "lon_deg", "edge", "offset_m", "bias_deg", "step_scale", "support", "distance_m"):
        np.testing.assert_array_equal(getattr(b, name), getattr(a, name), err_msg=name)
    assert b.decisions == a.decisions and len(a.decisions) >= 6
    assert b.path == a.path


def test_lineage_and_support_are_the_full_historys(runs) -> None:  # type: ignore[no-untyped-def]
    _net, _tr, _g, cfg, full, pruned = runs
    h = full.hist
    best = int(np.argmax(h.weight[-1]))
    assert int(np.argmax(pruned.hist.final_weights())) == best
    lin = h.lineage(best)
    rows = np.arange(lin.size)
    got = pruned.hist.lineage(best)
    for name in ("edge", "dir", "off_m", "via", "dist_m", "bias_deg", "scale"):
        np.testing.assert_array_equal(got[name], getattr(h, name)[rows, lin], err_msg=name)
    from navpdr.matching.match import _support

    np.testing.assert_array_equal(got["support"], _support(h, lin, cfg.runs.confidence_lag_steps))


def test_exit_share_from_checkpoints_equals_the_full_rows(runs) -> None:  # type: ignore[no-untyped-def]
    _net, _tr, _g, cfg, full, pruned = runs
    h = full.hist
    k = h.edge.shape[0] - 1
    rng = np.random.default_rng(5)
    # rows with a node crossed; asked out of order (the recomputed rows are re-used or recomputed)
    crossed = np.flatnonzero((h.via >= 0).any(axis=1))
    picks = [*rng.choice(crossed, 12, replace=False).tolist(), k - 3, 1]
    for row in picks:
        j = int(np.flatnonzero(h.via[row] >= 0)[0]) if (h.via[row] >= 0).any() else 0
        nd, onto = int(h.via[row, j]), int(h.edge[row, j])
        window = cfg.runs.confidence_window_steps
        want = _decision_confidence(h, row, nd, onto, cfg.runs.confidence_lag_steps, window)
        lo = max(row - window, 1)
        got = pruned.exit_share(min(row + cfg.runs.confidence_lag_steps, k), lo, nd, onto)
        assert got == want, row


def test_the_store_keeps_only_the_reachable_ancestry(runs) -> None:  # type: ignore[no-untyped-def]
    _net, _tr, _g, cfg, full, pruned = runs
    h, p = pruned.hist, cfg.particles.n_particles
    n_rows = h.first_w
    starts = h.row_start[: n_rows + 1]
    per_row = np.diff(starts)
    assert per_row.min() >= 1 and per_row.max() <= p
    # every stored entry of row t - 1 is the parent of one in row t (dead branches are dropped)
    parent = h.c["parent"]
    for t in range(1, n_rows):
        assert set(parent[starts[t] : starts[t + 1]].tolist()) == set(range(per_row[t - 1]))
    # bounded: far fewer entries than the full history, and the deep rows the fewest
    assert h.entries < 0.25 * h.n_rows * p
    assert per_row[: n_rows // 2].mean() < 0.1 * p
    # a full history of the same run holds every particle of every row
    assert full.hist.edge.size == h.n_rows * p


def test_released_run_holds_nothing(runs) -> None:  # type: ignore[no-untyped-def]
    _net, _tr, g, cfg, _full, _pruned = runs
    net = grid_network()
    tr = walk_path(net, LOOP[:3]).track
    r = H.PrunedRun(g, cfg, filter_start(tr, net, cfg), offline_inputs(tr, net, None, cfg)).run()
    assert r.checkpoints and r.hist.entries > 0
    r.release()
    assert not r.checkpoints and r.hist.entries == 0

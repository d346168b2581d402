"""Bounded-memory filter history for offline matching: only the ancestry that can still be reached.

A full :class:`~navpdr.matching.filter.History` keeps every particle of every step (33 B per particle-step,
66 kB per step at 2000 particles: 0.45 GB for a 1-hour walk). What decoding reads of it is far less:

* the lineage of the best final particle and the genealogical smoother (:func:`navpdr.matching.match._smooth`)
  read only the ancestors of the final particles;
* the lag-L support of a row k (``match._support``) reads the whole population at row k + L traced back to
  row k, but only at the lineage's particle, which is an ancestor of the final particles: it is computed as
  the filter passes row k + L, for every particle of row k, and kept with the row;
* a decision's confidence (``match._decision_confidence``) reads whole rows around the decision, which is
  known only once the lineage is: those rows are recomputed from a checkpoint of the filter's state (the
  filter is deterministic, so they are bit-identical to the rows of the run).

:class:`PrunedHistory` keeps the last rows in full (a window of at least L + 1 rows) and, every
:data:`COMPACT_EVERY` steps, moves the oldest window rows into a compact store holding only the ancestors of
the current particles, pruning the rows already there to the same ancestry (a lineage that died out is
dropped back to where it branched). Every value decoding reads is the one the full history gives, so the
match is byte-identical; the memory is the window, the ancestral tree (a few hundred particles per row on
long walks, falling with depth), the checkpoints (:data:`CHECKPOINT_EVERY`) and the per-step log-likelihood.

Units and frames as in :mod:`navpdr.matching.filter` (metres along edges, degrees, network frame).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numba as nb
import numpy as np
import numpy.typing as npt

from navpdr.matching import _kernels as _k
from navpdr.matching.filter import _FIELDS, History, ParticleFilter

if TYPE_CHECKING:
    from navpdr.matching.config import MatchConfig
    from navpdr.matching.core import FilterStart, StepInput
    from navpdr.matching.graph import MatchGraph

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

#: Steps between compactions of the window into the ancestral store.
COMPACT_EVERY = 64
#: Steps between checkpoints of the filter's state (the rows around a decision are recomputed from one).
CHECKPOINT_EVERY = 64
#: The compact store's fields and dtypes: the full history's but the weight (``parent``: index into the previous
#: row's entries), and ``support``: the lag-L support of the entry's edge and direction, float64 as
#: ``match._support`` sums it.
_COMPACT: tuple[tuple[str, type], ...] = (*_FIELDS[:7], ("parent", np.int32), ("support", np.float64))
assert [name for name, _ in _FIELDS[:7]] == ["edge", "off_m", "dir", "via", "bias_deg", "scale", "dist_m"]


# ------------------------------------------------------------------------------------------ kernels
@nb.njit(cache=True)
def _row_support(
    parent: Any, edge: Any, direction: Any, weight: Any, sup: Any, k: int, r: int, acc: Any, n_k: int, n_r: int
) -> None:
    """``sup[k, j]`` for every active particle j (< ``n_k``) of window row k: the weight at row r (>= k) of the
    particles whose ancestor at k has j's edge and direction — what ``_kernels.support`` sums for the lineage's
    particle, in the same order (float64 sums of float32 weights, particle order; the ``n_r`` active particles
    of row r, the others weigh 0). ``acc``: zeros, 2 × edges."""
    n_p = n_r
    a = np.empty(n_p, np.int64)
    for i in range(n_p):
        a[i] = i
    for q in range(r, k, -1):
        for i in range(n_p):
            a[i] = parent[q, a[i]]
    for i in range(n_p):
        j = a[i]
        acc[2 * edge[k, j] + (1 if direction[k, j] > 0 else 0)] += weight[r, i]
    for j in range(n_k):
        sup[k, j] = acc[2 * edge[k, j] + (1 if direction[k, j] > 0 else 0)]
    for i in range(n_p):
        j = a[i]
        acc[2 * edge[k, j] + (1 if direction[k, j] > 0 else 0)] = 0.0


@nb.njit(cache=True)
def _prune(w_parent: Any, n_w: int, c_parent: Any, row_start: Any, n_rows: int, last_orig: Any, n_last: int) -> Any:
    """Alive marks: (window rows, P) for the ancestors of window row ``n_w`` − 1's particles, and per compact
    entry (flat, False past the rows with deaths), with the lowest compact row holding a dead entry
    (``n_rows`` when none). Rows below one without deaths are all alive: each entry there is the parent of
    an entry of the row above."""
    n_p = w_parent.shape[1]
    alive_w = np.zeros((n_w, n_p), np.bool_)
    alive_w[n_w - 1, :] = True
    for q in range(n_w - 1, 0, -1):
        for i in range(n_p):
            if alive_w[q, i]:
                alive_w[q - 1, w_parent[q, i]] = True
    total = row_start[n_rows] if n_rows > 0 else 0
    alive_c = np.zeros(total, np.bool_)
    lowest = n_rows
    if n_rows == 0:
        return alive_w, alive_c, lowest
    lmap = np.full(n_p, -1, np.int64)
    for t in range(n_last):
        lmap[last_orig[t]] = t
    base = row_start[n_rows - 1]
    for i in range(n_p):
        if alive_w[0, i]:
            alive_c[base + lmap[w_parent[0, i]]] = True
    t = n_rows - 1
    while t >= 0:
        dead = False
        for e in range(row_start[t], row_start[t + 1]):
            if not alive_c[e]:
                dead = True
                break
        if not dead:
            break
        lowest = t
        if t > 0:
            below = row_start[t - 1]
            for e in range(row_start[t], row_start[t + 1]):
                if alive_c[e]:
                    alive_c[below + c_parent[e]] = True
        t -= 1
    return alive_w, alive_c, lowest


@nb.njit(cache=True)
def _rewrite(
    edge: Any, off: Any, direction: Any, via: Any, bias: Any, scale: Any, dist: Any, sup: Any, c_parent: Any,
    row_start: Any, n_rows: int, alive_c: Any, lowest: int,
) -> int:  # fmt: skip
    """Drop, in place, the dead entries of the compact rows ``lowest``.. (every field), renumbering the
    parents; returns the new entry count."""
    if lowest >= n_rows:
        return int(row_start[n_rows]) if n_rows > 0 else 0
    off0 = row_start[lowest]
    newidx = np.empty(row_start[n_rows] - off0, np.int64)
    w = off0
    prev_old = 0
    for t in range(lowest, n_rows):
        old_s, old_e = row_start[t], row_start[t + 1]
        row_start[t] = w
        for e in range(old_s, old_e):
            if alive_c[e]:
                newidx[e - off0] = w - row_start[t]
                p = c_parent[e]
                if t > lowest:
                    p = newidx[prev_old + p - off0]
                edge[w], off[w], direction[w], via[w] = edge[e], off[e], direction[e], via[e]
                bias[w], scale[w], dist[w], sup[w] = bias[e], scale[e], dist[e], sup[e]
                c_parent[w] = p
                w += 1
        prev_old = old_s
    row_start[n_rows] = w
    return int(w)


@nb.njit(cache=True)
def _last_alive(last_orig: Any, n_last: int, alive_c: Any, base: int) -> int:
    """Keep in ``last_orig`` the original indices of the last compact row's entries still alive."""
    m = 0
    for t in range(n_last):
        if alive_c[base + t]:
            last_orig[m] = last_orig[t]
            m += 1
    return m


@nb.njit(cache=True)
def _append_rows(
    keep: Any, w_edge: Any, w_off: Any, w_dir: Any, w_via: Any, w_bias: Any, w_scale: Any, w_dist: Any,
    w_parent: Any, w_sup: Any, edge: Any, off: Any, direction: Any, via: Any, bias: Any, scale: Any, dist: Any,
    parent: Any, sup: Any, row_start: Any, n_rows: int, at: int, last_orig: Any, n_last: int,
) -> int:  # fmt: skip
    """Append window rows 0..len(keep)-1 after compact row ``n_rows`` − 1 from entry ``at``: the entries where
    ``keep``, parents made local (the first row's through ``last_orig``); ``last_orig`` becomes the last
    appended row's particle indices; returns their count."""
    n_p = keep.shape[1]
    lmap = np.full(n_p, -1, np.int64)
    for t in range(n_last):
        lmap[last_orig[t]] = t
    for q in range(keep.shape[0]):
        row_start[n_rows + q] = at
        n = 0
        for i in range(n_p):
            if keep[q, i]:
                edge[at], off[at], direction[at], via[at] = w_edge[q, i], w_off[q, i], w_dir[q, i], w_via[q, i]
                bias[at], scale[at], dist[at], sup[at] = w_bias[q, i], w_scale[q, i], w_dist[q, i], w_sup[q, i]
                parent[at] = lmap[w_parent[q, i]] if n_rows + q > 0 else 0
                last_orig[n] = i
                n += 1
                at += 1
        for i in range(n_p):
            lmap[i] = -1
        for t in range(n):
            lmap[last_orig[t]] = t
        n_last = n
    row_start[n_rows + keep.shape[0]] = at
    return n_last


@dataclass(eq=False)
class _Snapshot:
    """The filter's whole state after a row (enough to go on from it bit for bit)."""

    fs: FloatArray
    st: npt.NDArray[np.int32]
    ctr: IntArray
    rs: npt.NDArray[np.uint64]
    cadence: Any
    gnss_var_m2: float
    gnss_t_s: float
    gnss_along: Any = None

    @classmethod
    def of(cls, pf: ParticleFilter) -> _Snapshot:
        """``pf``'s state (the int rows as int32: edges, nodes and particle indices fit)."""
        return cls(pf._fs.copy(), pf._st.astype(np.int32), pf._ctr.copy(), pf._rs.copy(), copy.deepcopy(pf._cadence),
                   pf._gnss_var_m2, pf._gnss_t_s, copy.deepcopy(pf._along))  # fmt: skip

    def restore(self, pf: ParticleFilter) -> ParticleFilter:
        """A copy of ``pf`` (same graph and parameters) in this state."""
        out = copy.copy(pf)
        out._fs, out._ctr, out._rs = self.fs.copy(), self.ctr.copy(), self.rs.copy()
        out._st = self.st.astype(np.int64)
        out._cadence = copy.deepcopy(self.cadence)
        out._gnss_var_m2, out._gnss_t_s = self.gnss_var_m2, self.gnss_t_s
        out._along = copy.deepcopy(self.gnss_along)
        return out


class PrunedHistory:
    """The rows 0..K of a filter run, stored as the ancestry of the current particles (see the module).

    Rows are added by :meth:`record` (in order) and read, once the run has ended (:meth:`finish`), by
    :meth:`lineage`, :meth:`smooth_sweeps` and :meth:`exit_share`, which return what the same readings of a
    full :class:`History` give."""

    def __init__(self, n_particles: int, n_edges: int, lag: int) -> None:
        self.n_p = int(n_particles)
        self.lag = int(lag)
        self.window = max(self.lag + 1, 2)
        cap = self.window + COMPACT_EVERY
        self.w = History.empty(cap, self.n_p)
        self.w_sup = np.zeros((cap, self.n_p))
        self.w_n = np.zeros(cap, np.int64)  # active particles of each window row (the adaptive count)
        self.n_w = 0  # window rows filled; window row i is history row self.first_w + i
        self.first_w = 0
        self.c: dict[str, npt.NDArray[Any]] = {name: np.zeros(0, dt) for name, dt in _COMPACT}
        self.row_start = np.zeros(1, np.int64)  # compact row t: entries row_start[t]..row_start[t+1]
        self.last_orig = np.zeros(self.n_p, np.int64)  # particle index of each entry of the last compact row
        self.n_last = 0
        self._acc = np.zeros(2 * max(int(n_edges), 1))
        self.loglik: list[float] = []
        self.finished = False

    @property
    def n_rows(self) -> int:
        """Rows recorded (K + 1 once the run has ended)."""
        return self.first_w + self.n_w

    @property
    def entries(self) -> int:
        """Particle entries held: the compact store's plus the window's."""
        return int(self.row_start[self.first_w]) + self.n_w * self.n_p

    def record(self, pf: ParticleFilter, parent: IntArray, loglik: float) -> None:
        """Store ``pf``'s state as the next row (its resampling ``parent`` indices and log mean likelihood)."""
        pf.record(self.w, self.n_w, parent, loglik)
        self.w_n[self.n_w] = pf.n_active
        self.loglik.append(float(loglik))
        self.n_w += 1
        k = self.n_w - 1 - self.lag  # the row whose lag-L support is now known
        if k >= 0:
            w, r = self.w, self.n_w - 1
            _row_support(w.parent, w.edge, w.dir, w.weight, self.w_sup, k, r, self._acc, self.w_n[k], self.w_n[r])
        if self.n_w == self.w.edge.shape[0]:
            self._compact(self.n_w - self.window)

    def finish(self) -> None:
        """The run has ended: the support of the last L rows (read L rows later, or at the last row); the
        compact arrays are cut to their contents."""
        w = self.w
        r = self.n_w - 1
        for k in range(max(self.n_w - self.lag, 0), self.n_w):
            _row_support(w.parent, w.edge, w.dir, w.weight, self.w_sup, k, r, self._acc, self.w_n[k], self.w_n[r])
        n = int(self.row_start[self.first_w])
        self.c = {name: arr[:n].copy() for name, arr in self.c.items()}
        self.row_start = self.row_start[: self.first_w + 1].copy()
        self.finished = True

    def _compact(self, n_move: int) -> None:
        """Move the oldest ``n_move`` window rows into the compact store, keeping (there and in the rows
        already stored) only the ancestors of the window's last row."""
        w, n_rows = self.w, self.first_w
        c_parent = self.c["parent"]
        alive_w, alive_c, lowest = _prune(
            w.parent, self.n_w, c_parent, self.row_start, n_rows, self.last_orig, self.n_last
        )
        if n_rows > 0:
            self.n_last = _last_alive(self.last_orig, self.n_last, alive_c, int(self.row_start[n_rows - 1]))
        c = self.c
        total = _rewrite(
            c["edge"], c["off_m"], c["dir"], c["via"], c["bias_deg"], c["scale"], c["dist_m"], c["support"],
            c_parent, self.row_start, n_rows, alive_c, lowest,
        )  # fmt: skip
        keep = alive_w[:n_move]
        add = int(keep.sum())
        self._reserve(total + add, n_rows + n_move)
        self._append(keep, total)
        # the window's rows not moved go to its front
        rest = slice(n_move, self.n_w)
        for name, _ in (*_COMPACT[:7], ("weight", None), ("parent", None)):
            a = getattr(w, name)
            a[: self.n_w - n_move] = a[rest]
        self.w_sup[: self.n_w - n_move] = self.w_sup[rest]
        self.w_n[: self.n_w - n_move] = self.w_n[rest]
        self.n_w -= n_move
        self.first_w += n_move

    def _reserve(self, entries: int, rows: int) -> None:
        """Grow the compact arrays (by half again) to hold ``entries`` entries and ``rows`` rows."""
        size = self.c["edge"].size
        if entries > size:
            new = max(entries, size + size // 2, 4 * self.n_p)
            for name, arr in self.c.items():
                grown = np.zeros(new, arr.dtype)
                grown[:size] = arr
                self.c[name] = grown
        if rows + 1 > self.row_start.size:
            grown_rs = np.zeros(max(rows + 1, self.row_start.size + self.row_start.size // 2), np.int64)
            grown_rs[: self.row_start.size] = self.row_start
            self.row_start = grown_rs

    def _append(self, keep: npt.NDArray[np.bool_], total: int) -> None:
        """Append the window rows 0..len(keep)-1, their entries where ``keep``, parents made local."""
        w, c = self.w, self.c
        self.n_last = _append_rows(
            keep, w.edge, w.off_m, w.dir, w.via, w.bias_deg, w.scale, w.dist_m, w.parent, self.w_sup,
            c["edge"], c["off_m"], c["dir"], c["via"], c["bias_deg"], c["scale"], c["dist_m"], c["parent"],
            c["support"], self.row_start, self.first_w, total, self.last_orig, self.n_last,
        )  # fmt: skip

    # ------------------------------------------------------------------------------ reading (after finish)
    def final_weights(self) -> npt.NDArray[np.float32]:
        """(P,) the last row's normalised weights."""
        out: npt.NDArray[np.float32] = self.w.weight[self.n_w - 1]
        return out

    def lineage(self, final: int) -> dict[str, npt.NDArray[Any]]:
        """Per row 0..K, the fields of the ancestor of particle ``final`` (edge, dir, off_m, via, dist_m,
        bias_deg, scale, support) and, as ``index``, its particle index (window rows) or −1 (compact rows)."""
        n, k_w = self.n_rows, self.first_w
        out: dict[str, npt.NDArray[Any]] = {name: np.zeros(n, dt) for name, dt in _COMPACT if name != "parent"}
        out["index"] = np.full(n, -1, np.int64)
        i = int(final)
        for q in range(self.n_w - 1, -1, -1):
            for name, _ in _COMPACT:
                if name == "support":
                    out[name][k_w + q] = self.w_sup[q, i]
                elif name != "parent":
                    out[name][k_w + q] = getattr(self.w, name)[q, i]
            out["index"][k_w + q] = i
            i = int(self.w.parent[q, i])
        if k_w > 0:
            lmap = {int(o): t for t, o in enumerate(self.last_orig[: self.n_last].tolist())}
            j = lmap[i]
            for t in range(k_w - 1, -1, -1):
                e = int(self.row_start[t]) + j
                for name, _ in _COMPACT:
                    if name != "parent":
                        out[name][t] = self.c[name][e]
                j = int(self.c["parent"][e])
        return out

    def ancestry_sweeps(self) -> _Sweeper:
        """The backward sweeps over the final particles' ancestry that the smoother makes."""
        return _Sweeper(self)


class _Sweeper:
    """Sweeps from the last row to row 0 over the ancestors of every final particle (window then store)."""

    def __init__(self, h: PrunedHistory) -> None:
        self.h = h

    def on_path(self, check_rows: IntArray, e_lin: IntArray, d_lin: IntArray) -> tuple[Any, FloatArray]:
        """(P,) whether each final particle's ancestor is on the lineage's edge and direction at every row of
        ``check_rows``, and (P,) its ancestor's offset at row 0 (metres)."""
        h = self.h
        check = np.zeros(h.n_rows, np.bool_)
        check[np.asarray(check_rows, np.int64)] = True
        same, off0 = _sweep_on_path(
            h.w.parent, h.w.edge, h.w.dir, h.w.off_m, h.n_w, h.first_w, h.c["parent"], h.c["edge"], h.c["dir"],
            h.c["off_m"], h.row_start, h.last_orig, h.n_last, check, np.asarray(e_lin, np.int64),
            np.asarray(d_lin, np.int64),
        )  # fmt: skip
        return same, off0

    def means(self, ws: FloatArray, start: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``_kernels.ancestry_means`` over the final particles' ancestry: per row the ``ws``-weighted sums
        of distance walked + ``start``, bias and scale (the same float64 sums, in particle order)."""
        h = self.h
        arc, bias, sc = _sweep_means(
            h.w.parent, h.w.dist_m, h.w.bias_deg, h.w.scale, h.n_w, h.first_w, h.c["parent"], h.c["dist_m"],
            h.c["bias_deg"], h.c["scale"], h.row_start, h.last_orig, h.n_last, np.asarray(ws, np.float64),
            np.asarray(start, np.float64),
        )  # fmt: skip
        return arc, bias, sc

    def at_row(self, row: int) -> tuple[FloatArray, FloatArray]:
        """(P,) each final particle's ancestor at ``row``: its offset along its edge (metres from u) and its
        distance walked (metres), as float64."""
        h = self.h
        off, dist = _sweep_at_row(
            h.w.parent, h.w.off_m, h.w.dist_m, h.n_w, h.first_w, h.c["parent"], h.c["off_m"], h.c["dist_m"],
            h.row_start, h.last_orig, h.n_last, int(row),
        )  # fmt: skip
        return off, dist


@nb.njit(cache=True)
def _to_store(a: Any, w_parent0: Any, last_orig: Any, n_last: int, n_p: int) -> None:
    """Step every final particle's ancestor from window row 0 into the last compact row (local index)."""
    lmap = np.full(n_p, -1, np.int64)
    for t in range(n_last):
        lmap[last_orig[t]] = t
    for i in range(a.size):
        a[i] = lmap[w_parent0[a[i]]]


@nb.njit(cache=True)
def _sweep_on_path(
    w_parent: Any, w_edge: Any, w_dir: Any, w_off: Any, n_w: int, first_w: int, c_parent: Any, c_edge: Any,
    c_dir: Any, c_off: Any, row_start: Any, last_orig: Any, n_last: int, check: Any, e_lin: Any, d_lin: Any,
) -> Any:  # fmt: skip
    n_p = w_edge.shape[1]
    a = np.arange(n_p)
    same = np.ones(n_p, np.bool_)
    off0 = np.zeros(n_p, np.float32)
    for q in range(n_w - 1, -1, -1):
        k = first_w + q
        if check[k]:
            for i in range(n_p):
                if w_edge[q, a[i]] != e_lin[k] or w_dir[q, a[i]] != d_lin[k]:
                    same[i] = False
        if k == 0:
            for i in range(n_p):
                off0[i] = w_off[q, a[i]]
        if q > 0:
            for i in range(n_p):
                a[i] = w_parent[q, a[i]]
    if first_w > 0:
        _to_store(a, w_parent[0], last_orig, n_last, n_p)
    for t in range(first_w - 1, -1, -1):
        b = row_start[t]
        if check[t]:
            for i in range(n_p):
                if c_edge[b + a[i]] != e_lin[t] or c_dir[b + a[i]] != d_lin[t]:
                    same[i] = False
        if t == 0:
            for i in range(n_p):
                off0[i] = c_off[b + a[i]]
        else:
            for i in range(n_p):
                a[i] = c_parent[b + a[i]]
    return same, off0


@nb.njit(cache=True)
def _sweep_at_row(
    w_parent: Any, w_off: Any, w_dist: Any, n_w: int, first_w: int, c_parent: Any, c_off: Any, c_dist: Any,
    row_start: Any, last_orig: Any, n_last: int, row: int,
) -> Any:  # fmt: skip
    n_p = w_off.shape[1]
    a = np.arange(n_p)
    off, dist = np.zeros(n_p), np.zeros(n_p)
    for q in range(n_w - 1, -1, -1):
        if first_w + q == row:
            for i in range(n_p):
                off[i], dist[i] = w_off[q, a[i]], w_dist[q, a[i]]
            return off, dist
        if q > 0:
            for i in range(n_p):
                a[i] = w_parent[q, a[i]]
    if first_w > 0:
        _to_store(a, w_parent[0], last_orig, n_last, n_p)
    for t in range(first_w - 1, -1, -1):
        b = row_start[t]
        if t == row:
            for i in range(n_p):
                off[i], dist[i] = c_off[b + a[i]], c_dist[b + a[i]]
            return off, dist
        if t > 0:
            for i in range(n_p):
                a[i] = c_parent[b + a[i]]
    return off, dist


@nb.njit(cache=True)
def _sweep_means(
    w_parent: Any, w_dist: Any, w_bias: Any, w_scale: Any, n_w: int, first_w: int, c_parent: Any, c_dist: Any,
    c_bias: Any, c_scale: Any, row_start: Any, last_orig: Any, n_last: int, ws: Any, start: Any,
) -> Any:  # fmt: skip
    n_p = ws.size
    n_rows = first_w + n_w
    arc, bias, sc = np.zeros(n_rows), np.zeros(n_rows), np.zeros(n_rows)
    a = np.arange(n_p)
    for q in range(n_w - 1, -1, -1):
        x = y = z = 0.0
        for i in range(n_p):
            wi = ws[i]
            if wi != 0.0:
                j = a[i]
                x += wi * (w_dist[q, j] + start[i])
                y += wi * np.float64(w_bias[q, j])
                z += wi * np.float64(w_scale[q, j])
        arc[first_w + q], bias[first_w + q], sc[first_w + q] = x, y, z
        if q > 0:
            for i in range(n_p):
                a[i] = w_parent[q, a[i]]
    if first_w > 0:
        _to_store(a, w_parent[0], last_orig, n_last, n_p)
    for t in range(first_w - 1, -1, -1):
        b = row_start[t]
        x = y = z = 0.0
        for i in range(n_p):
            wi = ws[i]
            if wi != 0.0:
                j = b + a[i]
                x += wi * (c_dist[j] + start[i])
                y += wi * np.float64(c_bias[j])
                z += wi * np.float64(c_scale[j])
        arc[t], bias[t], sc[t] = x, y, z
        if t > 0:
            for i in range(n_p):
                a[i] = c_parent[b + a[i]]
    return arc, bias, sc


# ------------------------------------------------------------------------------------------ the run
class PrunedRun:
    """An offline filter run (as :class:`navpdr.matching.core.FilterRun`) whose rows are a
    :class:`PrunedHistory`, with a checkpoint of the filter's state every :data:`CHECKPOINT_EVERY` rows
    from which :meth:`exit_share` recomputes the rows around a decision."""

    def __init__(self, g: MatchGraph, config: MatchConfig, start: FilterStart, inputs: Sequence[StepInput]) -> None:
        self.config = config
        self.inputs = inputs
        self.pf = ParticleFilter(g, config, start.xy, start.acc_m, start.scale_centre)
        self.hist = PrunedHistory(config.particles.n_particles, int(g.edge_u.size), config.runs.confidence_lag_steps)
        self.checkpoints: dict[int, _Snapshot] = {}
        self.loglik_sum = 0.0
        self._cursor: tuple[ParticleFilter, int, list[tuple[Any, ...]]] | None = None
        self._record(np.arange(config.particles.n_particles), 0.0)

    def _record(self, parent: IntArray, ll: float) -> None:
        row = self.hist.n_rows
        self.hist.record(self.pf, parent, ll)
        if row % CHECKPOINT_EVERY == 0:
            self.checkpoints[row] = _Snapshot.of(self.pf)

    def run(self) -> PrunedRun:
        """Make every step of the inputs, then :meth:`PrunedHistory.finish`."""
        for s in self.inputs:
            parent, ll = s.step(self.pf)
            self._record(parent, ll)
            self.loglik_sum += ll
        self.hist.finish()
        return self

    @property
    def evidence(self) -> float:
        """Mean log-likelihood per step (0 without steps)."""
        return self.loglik_sum / max(self.hist.n_rows - 1, 1)

    def release(self) -> None:
        """Free the run's rows and checkpoints (the run must not be read afterwards)."""
        self.checkpoints.clear()
        self._cursor = None
        self.hist = PrunedHistory(1, 1, 0)

    def exit_share(self, row_from: int, row_to: int, node: int, onto_edge: int) -> float:
        """``_path.exit_share`` over rows ``row_from`` down to ``row_to`` (the weight read at ``row_from``):
        from the window when it still holds them, else from rows recomputed from a checkpoint."""
        h = self.hist
        rows = np.arange(row_from, row_to - 1, -1, dtype=np.int64)
        if row_to >= h.first_w:
            w = h.w
            share: float = _k.exit_share(
                w.via, w.edge, w.parent, w.weight, rows - h.first_w, row_from - h.first_w, node, onto_edge
            )
            return share
        base, via, edge, parent, weight = self._rows(row_to, row_from)
        share = _k.exit_share(via, edge, parent, weight, rows - base, row_from - base, node, onto_edge)
        return share

    def _rows(self, lo: int, hi: int) -> tuple[int, Any, Any, Any, Any]:
        """Full rows ``base``..``hi`` (base <= lo) as (base, via, edge, parent, weight) arrays, stepping the
        filter again from a checkpoint (or on from the rows the last call recomputed)."""
        ck = (lo // CHECKPOINT_EVERY) * CHECKPOINT_EVERY
        cur = self._cursor
        if cur is None or cur[1] - len(cur[2]) + 1 > lo or cur[1] < ck:
            pf = self.checkpoints[ck].restore(self.pf)
            st, fs = pf._st, pf._fs
            cur = (pf, ck, [(st[_k.VIA].astype(np.int32), st[_k.EDGE].astype(np.int32),
                             st[_k.PARENT].astype(np.int32), fs[_k.W].astype(np.float32))])  # fmt: skip
        pf, at, rows = cur
        while at < hi:
            s = self.inputs[at]  # row at + 1 is after step at + 1 (inputs[at])
            parent, _ll = s.step(pf)
            st, fs = pf._st, pf._fs
            rows.append((st[_k.VIA].astype(np.int32), st[_k.EDGE].astype(np.int32), parent.astype(np.int32),
                         fs[_k.W].astype(np.float32)))  # fmt: skip
            at += 1
        first = at - len(rows) + 1
        drop = max(lo - first, 0)
        del rows[:drop]
        first += drop
        self._cursor = (pf, at, rows)
        sel = rows[: hi - first + 1]
        return first, *(np.stack([r[f] for r in sel]) for f in range(4))  # type: ignore[return-value]

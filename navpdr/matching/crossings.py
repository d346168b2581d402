"""The one builder of node crossings, for offline matching and the online session alike.

A decoded walk is a sequence of rows (edge, direction, offset, node crossed by the filter's move: ``via``).
Offline matching feeds the rows of its kept lineage all at once (:meth:`CrossingBuilder.feed_many`, then
:meth:`CrossingBuilder.flush`); the online session feeds each row it reports, at its fixed lag
(:meth:`CrossingBuilder.feed`). Both forms run the same rule on every row, so the same rows give the same
crossings by construction. The rule, given the last stay (edge ``pe`` walked ``pd``, its node ahead ``H``)
and a row (``e``, ``d``, ``via``):

1. on the same edge and direction: nothing, unless ``e`` is a loop (``H`` is its own tail) and the move
   crossed ``H``: once round the loop, through its node;
2. back on the edge and direction the last crossing left, with no node crossed, when that crossing went
   onto another edge: it was premature (the hypothesis reached the node early): undone (a U-turn, at a
   junction or a dead end, then a turn-back is kept: the node was reached);
3. the same edge the other way with no node crossed: a turn-back mid-edge (node −1); entered at its tail
   ``via`` = the node behind: a turn-back, then that crossing;
4. entered at its tail ``H``: one crossing at ``H``, whatever node the move crossed last;
5. entered at its tail ``via``, a node within ``Decoding.bridge_max_m`` of ``H``: several short edges within
   one step, bridged along the shortest path from ``H`` to ``via``;
6. otherwise the decoded hypothesis jumped: entered at the node of the last crossing: that exit was
   revised (the last crossing re-issued onto ``e``); else re-acquired: entered at its tail from ``pe``.

Rules 4 and 6 are what a walker expects of a jump (they reached the new street through a node, not by
teleporting mid-edge). A lineage of the filter never jumps (every change of edge crosses a node, the tail
of the edge entered, within one step's travel), so offline meets rules 1–5 only; the session's reported
rows jump whenever the filter changes its mind.

Out-and-back excursions shorter than ``Decoding.spur_m`` that turn mid-edge or at a junction are cut as soon as
the stay after them begins, unless they reach the far node of their edge and :attr:`CrossingBuilder.walked`
says they were walked (:meth:`CrossingBuilder._cut_spurs`; the scan resumes where it stopped, so cutting
while feeding is the same as cutting once at the end). Frames and units: offsets metres from the edge's u end;
graph indices are :class:`MatchGraph` node and edge indices; a direction is +1 (u → v) or −1 (v → u).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from navpdr.matching._path import Crossing, bridge_crossings, edge_head, edge_tail
from navpdr.matching.config import Decoding
from navpdr.matching.graph import MatchGraph
from navpdr.matching.network import MatchNetwork

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass
class Stay:
    """A stay of the decoded walk on one edge: walked ``dir`` (±1) from offset ``off_from`` to ``off_to``
    (metres from the edge's u end; ``off_to`` is final once the next stay begins, or at the flush);
    ``sid`` its id (kept when stays before it are cut); ``beyond_m`` how far the out-and-back excursions cut
    at its end reached past it (metres), so that a long excursion is not cut one short edge at a time."""

    edge: int
    dir: int
    off_from: float
    off_to: float
    sid: int
    beyond_m: float = 0.0  # how far (metres) the excursions cut at its end reached past it


def tail_off(g: MatchGraph, e: int, d: int) -> float:
    """Offset (metres from u) at which edge ``e`` walked ``d`` is entered."""
    return 0.0 if d > 0 else float(g.edge_length_m[e])


def head_off(g: MatchGraph, e: int, d: int) -> float:
    """Offset (metres from u) at which edge ``e`` walked ``d`` is left."""
    return float(g.edge_length_m[e]) if d > 0 else 0.0


class CrossingBuilder:
    """Stays and node crossings of a decoded walk, built row by row (the module docstring has the rule).

    Row 0 (``edge0`` walked ``dir0``, at ``off0`` metres) starts the first stay at its edge's tail. Then
    :meth:`feed` rows 1, 2, … one at a time, or :meth:`feed_many` all of them, and :meth:`flush` at the
    end. ``crossings[j]`` starts ``stays[j + 1]`` (its ``row`` the row fed); ``network`` is needed only to
    bridge several nodes within one step (its shortest paths); ``decoding`` the spur and bridge lengths."""

    def __init__(
        self,
        network: MatchNetwork | None,
        g: MatchGraph,
        edge0: int,
        dir0: int,
        off0: float,
        walked: Callable[[Stay, Stay, Stay], bool] | None = None,
        decoding: Decoding | None = None,
    ) -> None:
        self.network, self.g = network, g
        #: the spur and bridge lengths (metres; default: :class:`~navpdr.matching.config.Decoding`'s)
        self.decoding = decoding if decoding is not None else Decoding()
        self.stays = [Stay(int(edge0), int(dir0), tail_off(g, int(edge0), int(dir0)), 0.0, 0)]
        self.crossings: list[Crossing] = []
        #: removed stay id -> (stay id, True: at that stay's start | False: at the row's own offset on it)
        self.alias: dict[int, tuple[int, bool]] = {}
        self.stay_of_row: list[int] = [0]  # stay id of each row fed (row 0 included)
        self._off = float(off0)  # offset of the last row fed
        self._sids = 1
        self._scan = 1  # where the spur scan resumes
        self._low = 0  # first crossing index changed since the last feed returned
        #: judge of a short out-and-back to the far node of its edge: ``walked(out, back, after)`` (the stays)
        #: True keeps it (offline and the session: the PDR's headings, :func:`navpdr.matching.match._spur_walked`);
        #: None: cut
        self.walked = walked

    # ------------------------------------------------------------------------------------ feeding
    def feed(self, row: int, e: int, d: int, off: float, via: int) -> int:
        """Add row ``row`` (edge, direction, offset metres, node crossed or −1); returns the index of the first
        crossing that changed (``len(crossings)`` when none did): crossings from there on are new or revised."""
        self._low = len(self.crossings)
        last = self.stays[-1]
        if e != last.edge or d != last.dir or via >= 0:
            self._row(row, int(e), int(d), int(via))
        self.stay_of_row.append(self.stays[-1].sid)
        self._off = float(off)
        return min(self._low, len(self.crossings))

    def feed_many(self, edge: IntArray, direction: IntArray, off_m: FloatArray, via: IntArray) -> None:
        """Feed rows 1..K of per-row arrays (row 0 is the one the builder was made with): the same as
        :meth:`feed` on each row in turn, with the rows that change nothing skipped in one pass."""
        e_l, d_l, v_l = (np.asarray(x, dtype=np.int64) for x in (edge, direction, via))
        off_l = np.asarray(off_m, dtype=np.float64)
        # a row changes nothing when it stays on the last stay's edge and direction without crossing a node;
        # every row keeps the last stay on its own edge and direction, so that is the previous row's
        changed = np.flatnonzero((v_l[1:] >= 0) | (e_l[1:] != e_l[:-1]) | (d_l[1:] != d_l[:-1])) + 1
        rows = self.stay_of_row
        for row in changed.tolist():
            rows.extend([self.stays[-1].sid] * (row - len(rows)))
            self._off = float(off_l[row - 1])
            self.feed(row, int(e_l[row]), int(d_l[row]), float(off_l[row]), int(v_l[row]))
        rows.extend([self.stays[-1].sid] * (e_l.size - len(rows)))
        self._off = float(off_l[-1])

    def flush(self) -> list[Stay]:
        """The walk has ended: the last stay runs on to its edge's head. Returns the stays."""
        last = self.stays[-1]
        last.off_to = head_off(self.g, last.edge, last.dir)
        return self.stays

    # ------------------------------------------------------------------------------------ the rule
    def _row(self, row: int, e: int, d: int, via: int) -> None:
        g, last = self.g, self.stays[-1]
        pe, pd = last.edge, last.dir
        ahead, behind, tail = edge_head(g, pe, pd), edge_tail(g, pe, pd), edge_tail(g, e, d)
        if e == pe and d == pd:  # 1. a loop walked round through its node, or nothing
            if via == ahead == tail:
                self._cross(Crossing(row, via, pe, pd, e, d))
            return
        prev = self.crossings[-1] if self.crossings else None
        if via < 0 and prev is not None and (prev.from_edge, prev.from_dir) == (e, d) and self._undoable(prev):
            self._undo()  # 2. the last crossing was premature
            return
        if via < 0 and e == pe:  # 3. turned back mid-edge
            self._turn_back(row, pe, pd)
        elif via >= 0 and via == tail and via == behind != ahead:  # 3. turned back, then crossed the node behind
            self._turn_back(row, pe, pd)
            self._cross(Crossing(row, via, pe, -pd, e, d))
        elif tail == ahead:  # 4. on through the node ahead
            self._cross(Crossing(row, ahead, pe, pd, e, d))
        elif via >= 0 and via == tail and self._near(ahead, via):  # 5. several short edges within one step
            assert self.network is not None, "bridging nodes needs the network's shortest paths"
            for c in bridge_crossings(self.network, g, row, ahead, via, pe, pd, e, d):
                self._cross(c)
        elif prev is not None and prev.node >= 0 and prev.node == tail:  # 6. a revised exit at the last node
            self._undo()
            self._cross(prev._replace(onto_edge=e, onto_dir=d))
        else:  # 6. re-acquired elsewhere: entered at its tail
            self._cross(Crossing(row, tail, pe, pd, e, d))

    def _undoable(self, c: Crossing) -> bool:
        """Whether crossing ``c`` can have been premature: through a node onto another edge. A U-turn (at a
        junction or a dead end) followed by a turn-back is kept: the node was reached, and what follows is
        the spur cut's to judge (which keeps any excursion that turned at a dead end)."""
        return c.node >= 0 and c.onto_edge != c.from_edge

    def _near(self, a: int, b: int) -> bool:
        """Nodes close enough (straight line) to be bridged by a shortest path within one step's travel."""
        return bool(np.hypot(*(self.g.node_xy[a] - self.g.node_xy[b])) <= self.decoding.bridge_max_m)

    def _turn_back(self, row: int, e: int, d: int) -> None:
        """A turn-back mid-edge where the last row stood: a new stay on the same edge, the other way."""
        self.stays[-1].off_to = self._off
        self._start(Crossing(row, -1, e, d, e, -d), self._off)

    def _cross(self, c: Crossing) -> None:
        """Leave the last stay by its head through ``c.node`` and start one on ``c.onto_edge`` at its tail."""
        self.stays[-1].off_to = head_off(self.g, c.from_edge, c.from_dir)
        self._start(c, tail_off(self.g, c.onto_edge, c.onto_dir))

    def _start(self, c: Crossing, off_from: float) -> None:
        self.crossings.append(c)
        self.stays.append(Stay(c.onto_edge, c.onto_dir, off_from, 0.0, self._sids))
        self._sids += 1
        self._cut_spurs()

    def _undo(self) -> None:
        """Drop the last crossing and the stay it began; the stay before goes on (its rows placed on it at
        their own offsets)."""
        self.crossings.pop()
        gone = self.stays.pop()
        self.alias[gone.sid] = (self.stays[-1].sid, False)
        self._low = min(self._low, len(self.crossings))
        self._scan = max(1, min(self._scan, len(self.stays) - 2))

    def _cut_spurs(self) -> None:
        """Cut out-and-back excursions shorter than ``Decoding.spur_m`` that turn mid-edge or at a junction (a
        hypothesis wiggling at a node or mid-edge, which no walker does), scanning on from where the last scan
        stopped (a triple of stays is judged once the third has begun, and nothing it reads changes after
        that). One that turns through a node of degree 1 or 2 is kept: no exit was in doubt there, so it is a
        turn (the filter's U-turn at a node, or a dead end's), or for the session's reported rows a turn
        beyond the node, out of the lag's sight. One that turns at the far node of its edge is kept too when
        :attr:`walked` says the walker made it (a short side way walked to its end and back is a path of its
        own, with a decision at both ends; a turn back mid-edge cannot be told from one at the node).
        An excursion's reach includes the ones already cut beyond its turn (a 30 m out-and-back over three
        10 m edges is no wiggle). With ``Decoding.spur_head_tol_m`` > 0 one that turns back within that many
        metres short of the far node turns at it."""
        g, stays, crossings, i = self.g, self.stays, self.crossings, self._scan
        while i + 2 < len(stays):
            s0, s1, s2 = stays[i], stays[i + 1], stays[i + 2]
            out_m, back_m = s0.dir * (s0.off_to - s0.off_from), s1.dir * (s1.off_to - s1.off_from)
            reach_m = max(out_m, back_m) + s0.beyond_m  # with the excursions already cut beyond its turn
            at_head = abs(s0.off_to - head_off(g, s0.edge, s0.dir)) < max(1e-6, self.decoding.spur_head_tol_m)
            turn_node = edge_head(g, s0.edge, s0.dir) if at_head else -1
            short = s1.edge == s0.edge and s1.dir == -s0.dir and reach_m < self.decoding.spur_m
            through_few = turn_node >= 0 and g.degree[turn_node] <= 2
            walked = turn_node >= 0 and self.walked is not None and self.walked(s0, s1, s2)
            if not short or through_few or walked:
                i += 1
                continue
            c_in, c_back = crossings[i - 1], crossings[i + 1]
            prev = stays[i - 1]
            if c_in.node >= 0 and c_back.node == c_in.node:  # node A -> out -> back to A: join at A
                crossings[i - 1 : i + 2] = [Crossing(c_in.row, c_in.node, prev.edge, prev.dir, s2.edge, s2.dir)]
                self.alias[s0.sid] = self.alias[s1.sid] = (s2.sid, True)
                prev.beyond_m = max(prev.beyond_m, reach_m)
                del stays[i : i + 2]
            elif c_in.node < 0 and c_back.node < 0 and s2.edge == s0.edge:  # flip, flip back: one stay
                if prev.edge != s0.edge or prev.dir != s2.dir:
                    i += 1
                    continue
                prev.off_to, prev.beyond_m = s2.off_to, s2.beyond_m
                for st in (s0, s1, s2):
                    self.alias[st.sid] = (prev.sid, False)
                del crossings[i - 1 : i + 2]
                del stays[i : i + 3]
            else:
                i += 1
                continue
            self._low = min(self._low, i - 1)
            i = max(i - 1, 1)
        self._scan = i

    # ------------------------------------------------------------------------------------ reading
    def row_stays(self) -> IntArray:
        """The stay id of every row fed, each resolved through the cuts to a stay still in :attr:`stays`,
        and whether the row is placed at that stay's start (True) or at its own offset (False): (K+1, 2)."""
        out = np.zeros((len(self.stay_of_row), 2), dtype=np.int64)
        rows = np.asarray(self.stay_of_row, dtype=np.int64)
        for sid in np.unique(rows).tolist():
            tgt, at_start = sid, False
            while tgt in self.alias:
                tgt, flag = self.alias[tgt]
                at_start = at_start or flag
            out[rows == sid] = (tgt, int(at_start))
        return out

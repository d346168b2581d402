"""Pieces shared by the offline (:mod:`navpdr.matching.match`) and online (:mod:`navpdr.matching.online`)
matchers: the graph cache, the GNSS fixes a walk uses, the look-ahead heading, node crossings, path segments,
turn angles and decision confidence.

Frames and units: positions in the network's local frame (metres east/north); bearings and headings in
degrees clockwise from north; times in seconds (walk time base). Graph indices are :class:`MatchGraph`
(= WalkNetwork) node and edge indices; a direction ``dir`` is +1 (u → v) or −1 (v → u).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from navpdr.matching.config import MatchConfig
from navpdr.matching.filter import History
from navpdr.matching.graph import MatchGraph
from navpdr.matching.network import MatchNetwork
from navpdr.matching.result import PathSegment
from navpdr.track import Track
from navpdr.walk import Positions

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class Crossing(NamedTuple):
    """A node crossing: at ``row`` (a filter row, or the step it is placed at), through ``node`` (node index,
    −1 for a turn-back mid-edge), from ``from_edge`` walked ``from_dir`` (±1) onto ``onto_edge`` walked
    ``onto_dir``."""

    row: int
    node: int
    from_edge: int
    from_dir: int
    onto_edge: int
    onto_dir: int


@dataclass(frozen=True)
class Fixes:
    """The GNSS fixes a walk's matching uses (those after the track's start, up to its last step, with
    accuracy at most ``MatchConfig.gnss.gnss_max_acc_m``), in time order.

    ``step`` (K,) index into the fixes of the fix used at each step, −1 none (the last fix of a step wins);
    ``xy`` (F, 2) network frame metres; ``sigma_m`` (F,) accuracy floored at ``gnss_min_sigma_m``;
    ``lat_deg``/``lon_deg`` (F,) WGS-84 degrees; ``acc_m`` (F,) accuracy in metres (unknown → default).
    """

    step: IntArray
    xy: FloatArray
    sigma_m: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    acc_m: FloatArray


@dataclass(frozen=True)
class UsableFixes:
    """GNSS fixes a match uses, in time order: time ``t_s`` (seconds, the walk's time base), ``lat_deg`` and
    ``lon_deg`` (WGS-84 degrees) and accuracy ``acc_m`` (metres)."""

    t_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    acc_m: FloatArray


def usable_fixes(track: Track, gnss: Positions | None, cfg: MatchConfig) -> UsableFixes:
    """The fixes of ``gnss`` a match of ``track`` uses (accuracy unknown → ``gnss_default_acc_m``): after its
    start, up to its last step, accuracy at most ``gnss_max_acc_m``; in time order (empty arrays when none)."""
    if gnss is None or len(gnss) == 0 or len(track) == 0:
        empty = np.zeros(0)
        return UsableFixes(empty, empty, empty, empty)
    assert gnss.acc_m is not None
    acc = np.where(np.isfinite(gnss.acc_m), gnss.acc_m, cfg.gnss.gnss_default_acc_m)
    use = (gnss.t_s > track.t0_s) & (gnss.t_s <= track.t_s[-1]) & (acc <= cfg.gnss.gnss_max_acc_m)
    return UsableFixes(gnss.t_s[use], gnss.lat_deg[use], gnss.lon_deg[use], acc[use])


def fixes_per_step(track: Track, gnss: Positions | None, network: MatchNetwork, cfg: MatchConfig) -> Fixes:
    """The :func:`usable_fixes` of ``gnss`` for ``track``, each assigned to the step it falls in (step k
    takes the fixes with t_{k−1} < t_fix <= t_k); positions converted to ``network``'s frame."""
    use = usable_fixes(track, gnss, cfg)
    t, lat, lon, acc = use.t_s, use.lat_deg, use.lon_deg, use.acc_m
    if t.size == 0:
        empty = np.zeros(0)
        return Fixes(np.full(len(track), -1, dtype=np.int64), np.zeros((0, 2)), empty, empty, empty, empty)
    xy = network.from_latlon(lat, lon)
    sigma = np.maximum(acc, cfg.gnss.gnss_min_sigma_m)
    step = np.searchsorted(track.t_s, t, side="left")  # step k with t_{k-1} < t_fix <= t_k
    per_step = np.full(len(track), -1, dtype=np.int64)
    per_step[step] = np.arange(t.size)  # the last fix of a step wins
    return Fixes(per_step, xy, sigma, lat, lon, acc)


def step_scale_centre(step_length_m: Sequence[float] | FloatArray, cfg: MatchConfig) -> float:
    """Centre of the step-scale prior: 1, or what brings the median PDR step length (metres) into the
    human range ``gait_step_min_m`` .. ``gait_step_max_m``."""
    med = float(np.median(step_length_m)) if len(step_length_m) else 0.0
    if med <= 0:
        return 1.0
    return float(np.clip(med, cfg.motion.gait_step_min_m, cfg.motion.gait_step_max_m) / med)


def circular_mean_deg(sin_sum: FloatArray, cos_sum: FloatArray) -> FloatArray:
    """Direction (degrees from north, 0..360) of the summed unit vectors (sums of sin, cos of headings)."""
    return np.asarray(np.degrees(np.arctan2(sin_sum, cos_sum)) % 360.0, dtype=np.float64)


def edge_tail(g: MatchGraph, edge: int, direction: int) -> int:
    """The node an edge is entered from when walked in ``direction``."""
    return int(g.edge_u[edge] if direction > 0 else g.edge_v[edge])


def edge_head(g: MatchGraph, edge: int, direction: int) -> int:
    """The node an edge is left by when walked in ``direction``."""
    return int(g.edge_v[edge] if direction > 0 else g.edge_u[edge])


def bridge_crossings(
    network: MatchNetwork,
    g: MatchGraph,
    row: int,
    exit_node: int,
    node: int,
    from_edge: int,
    from_dir: int,
    onto_edge: int,
    onto_dir: int,
) -> list[Crossing]:
    """The crossings at ``row`` when the walk leaves ``from_edge`` at ``exit_node`` and enters ``onto_edge``
    at ``node`` (several short edges within one step): along the network's shortest path between them."""
    nodes = network.shortest_path(exit_node, node)
    chain = network.path_edges(nodes)
    out: list[Crossing] = []
    cur_e, cur_d = from_edge, from_dir
    for a, ce in zip(nodes[:-1], chain, strict=True):
        cd = 1 if int(g.edge_u[ce]) == a else -1
        out.append(Crossing(row, int(a), cur_e, cur_d, int(ce), cd))
        cur_e, cur_d = int(ce), cd
    out.append(Crossing(row, node, cur_e, cur_d, onto_edge, onto_dir))
    return out


def path_segments(
    g: MatchGraph,
    labels: Sequence[str],
    node_ids: IntArray,
    t_rows: FloatArray,
    start_edge: int,
    start_dir: int,
    crossings: Iterable[Crossing],
    last_row: int,
) -> list[PathSegment]:
    """The path walked: one segment per stay on an edge, starting on ``start_edge`` (walked ``start_dir``)
    and split at every crossing; a crossing at no node (−1, a turn-back mid-edge) ends and starts a
    segment at node −1. ``t_rows`` the time (s) of rows 0..``last_row``; node ids are OSM ids."""
    path: list[PathSegment] = []
    seg_e, seg_d, seg_from = start_edge, start_dir, 0
    from_node = edge_tail(g, seg_e, seg_d)

    def close(to_row: int, to_node: int) -> None:
        path.append(
            PathSegment(
                edge=seg_e,
                street=labels[seg_e],
                from_node=int(node_ids[from_node]) if from_node >= 0 else -1,
                to_node=int(node_ids[to_node]) if to_node >= 0 else -1,
                step_from=seg_from,
                step_to=to_row,
                t_from_s=float(t_rows[seg_from]),
                t_to_s=float(t_rows[to_row]),
                length_m=float(g.edge_length_m[seg_e]),
            )
        )

    for row, node, _fe, _fd, ne, nd in crossings:
        close(row - 1 if row - 1 >= seg_from else row, node)
        seg_e, seg_d, seg_from, from_node = ne, nd, row, node
    close(last_row, edge_head(g, seg_e, seg_d))
    return path


def departure_bearing(g: MatchGraph, node: int, edge: int, leave_dir: int) -> float:
    """Bearing (degrees from north) at which ``edge`` leaves ``node`` walked in ``leave_dir`` (any direction
    when that one is not in the node's adjacency)."""
    row_e, row_d = g.adj_edge[node], g.adj_dir[node]
    hit = np.flatnonzero((row_e == edge) & (row_d == leave_dir))
    if hit.size == 0:
        hit = np.flatnonzero(row_e == edge)
    return float(g.adj_bearing_deg[node, hit[0]])


def turn_angle_deg(g: MatchGraph, node: int, from_edge: int, from_dir: int, onto_edge: int, onto_dir: int) -> float:
    """Signed turn angle (degrees, −180..180, positive = right) at ``node`` from ``from_edge`` walked
    ``from_dir`` onto ``onto_edge`` walked ``onto_dir``."""
    b_in = (departure_bearing(g, node, from_edge, -from_dir) + 180.0) % 360.0
    b_out = departure_bearing(g, node, onto_edge, onto_dir)
    return ((b_out - b_in + 180.0) % 360.0) - 180.0


def exit_share(hist: History, rows_down: Iterable[int], weight_row: int, node: int, onto_edge: int) -> float:
    """Decision confidence: of the particle weight at ``weight_row`` whose ancestry passed ``node`` in the
    history rows ``rows_down`` (from ``weight_row`` going back, in that order), the share whose latest pass
    left it along ``onto_edge``."""
    from navpdr.matching import _kernels  # compiled: the same loop over particles per row

    rows = np.fromiter(rows_down, dtype=np.int64)
    share: float = _kernels.exit_share(
        hist.via, hist.edge, hist.parent, hist.weight, rows, int(weight_row), int(node), int(onto_edge)
    )
    return share


def start_heading(
    g: MatchGraph, edge: IntArray, direction: IntArray, offset_m: FloatArray, walked_m: FloatArray, settle_m: float
) -> tuple[int, float]:
    """Row at which ``walked_m`` (metres from the start, per row) first reaches ``settle_m`` (at most the
    last row), and the matched travel bearing there (degrees, not yet wrapped to 0..360)."""
    last = len(edge) - 1
    r0 = min(int(np.searchsorted(walked_m, settle_m)), last)
    travel = float(g.bearing(edge[r0 : r0 + 1], offset_m[r0 : r0 + 1])[0]) + (180.0 if direction[r0] < 0 else 0.0)
    return r0, travel

"""Hand-made osmnx-style graphs and synthetic PDR tracks along known paths, for the matcher tests."""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from navpdr.geo import LocalFrame
from navpdr.network.walknetwork import WalkNetwork
from navpdr.track import Track

LAT0, LON0 = 34.9800, 135.9600
_FRAME = LocalFrame(LAT0, LON0)


def grid_graph(nx_: int = 5, ny: int = 5, spacing_m: float = 80.0, named: bool = True) -> nx.MultiDiGraph:
    """A square grid of streets (node id 1000 + 10·i + j at east i·spacing, north j·spacing), both directions.

    East-west streets are named "row j", north-south "col i" (unless ``named`` is False).
    """
    g = nx.MultiDiGraph()
    g.graph["crs"] = "epsg:4326"
    for i in range(nx_):
        for j in range(ny):
            lat, lon = _FRAME.to_latlon(i * spacing_m, j * spacing_m)
            g.add_node(1000 + 10 * i + j, y=float(lat), x=float(lon))

    def add(a: int, b: int, name: str) -> None:
        attrs = {"highway": "residential", "osmid": a * 100 + b}
        if named:
            attrs["name"] = name
        g.add_edge(a, b, **attrs)
        g.add_edge(b, a, **attrs)

    for i in range(nx_):
        for j in range(ny):
            n = 1000 + 10 * i + j
            if i + 1 < nx_:
                add(n, n + 10, f"row {j}")
            if j + 1 < ny:
                add(n, n + 1, f"col {i}")
    return g


def grid_network(**kw: object) -> WalkNetwork:
    """:func:`grid_graph` as a WalkNetwork."""
    return WalkNetwork.from_graph(grid_graph(**kw))  # type: ignore[arg-type]


def node(i: int, j: int) -> int:
    """OSM id of grid node (i, j)."""
    return 1000 + 10 * i + j


@dataclass
class Truth:
    """True per-step positions (network frame metres), the path's node ids and the synthetic track."""

    xy: np.ndarray
    track: Track
    nodes: list[int]


def walk_path(
    net: WalkNetwork,
    nodes: list[int],
    *,
    step_m: float = 0.7,
    dt_s: float = 0.55,
    bias_deg: float = 0.0,
    scale_err: float = 0.0,
    heading_noise_deg: float = 3.0,
    start_offset_m: tuple[float, float] = (0.0, 0.0),
    start_acc_m: float = 5.0,
    pause_at_step: int | None = None,
    pause_s: float = 0.0,
    seed: int = 1,
    back_at: float | None = None,
    cadence_hz: tuple[float, float, int] | None = None,
) -> Truth:
    """Walk along the straight segments between grid ``nodes`` (OSM ids), one step every ``step_m``.

    The PDR track's heading is the true one + ``bias_deg`` + Gaussian noise, its step length the true one
    × (1 + ``scale_err``); its start is ``start_offset_m`` (east, north) metres off the true start.
    ``back_at`` (0..1): turn around at that share of the first segment and walk back to ``nodes[0]``.
    ``cadence_hz`` (low, high, block steps): the walker alternates between the two cadences every block of
    steps, taking longer steps when faster (true length ∝ 0.33 + 0.26 f, scaled to a mean of ``step_m``)
    while the PDR reports every step as ``step_m`` long (a PDR with one fixed step length).
    """
    rng = np.random.default_rng(seed)
    pts = np.array([net.node_xy[net.node_index(n)] for n in nodes])
    if back_at is not None:
        mid = pts[0] + back_at * (pts[1] - pts[0])
        pts = np.array([pts[0], mid, pts[0]])
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.arange(1, int(cum[-1] / step_m) + 1) * step_m
    period = np.full(s.size, dt_s)
    if cadence_hz is not None:
        lo, hi, block = cadence_hz
        f = np.where((np.arange(4 * s.size) // block) % 2 == 0, lo, hi)
        lengths = (0.33 + 0.26 * f) * step_m / float(np.mean(0.33 + 0.26 * f))
        s = np.cumsum(lengths)
        keep = s <= cum[-1]
        s, period = s[keep], 1.0 / f[keep]
    idx = np.minimum(np.searchsorted(cum, s, side="right") - 1, seg.shape[0] - 1)
    f = (s - cum[idx]) / seg_len[idx]
    xy = pts[idx] + f[:, None] * seg[idx]
    prev = np.vstack([pts[:1], xy[:-1]])
    d = xy - prev
    true_heading = np.degrees(np.arctan2(d[:, 0], d[:, 1]))
    heading = true_heading + bias_deg + rng.normal(0.0, heading_noise_deg, s.size)
    length = np.hypot(d[:, 0], d[:, 1]) * (1.0 + scale_err)
    if cadence_hz is not None:
        length = np.full(s.size, step_m * (1.0 + scale_err))
    t = np.cumsum(period) if cadence_hz is not None else (np.arange(s.size) + 1) * dt_s
    if pause_at_step is not None:
        t[pause_at_step:] += pause_s
    start = pts[0] + np.asarray(start_offset_m)
    lat0, lon0 = net.to_latlon(start[None, :])
    frame = LocalFrame(float(lat0[0]), float(lon0[0]))
    track = Track.from_steps(t, length, heading, frame, t0_s=0.0, start_acc_m=start_acc_m)
    return Truth(xy=xy, track=track, nodes=nodes)


def position_error_m(net: WalkNetwork, lat: np.ndarray, lon: np.ndarray, truth: Truth) -> np.ndarray:
    """Distance (metres) between matched positions and the true positions, per step."""
    xy = net.from_latlon(lat, lon)
    return np.asarray(np.hypot(*(xy - truth.xy).T))

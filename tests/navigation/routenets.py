"""A small hand-made walk graph with one shortest route, for the routing and guidance tests.

Frame metres (east, north) from LAT0/LON0::

    G(0,100) ---Top St W--- D(100,100) ----Top St---- F(200,100)
                               |                        |
                             五条通                   Side St
                               |                        |
    A(0,0) -----East St----- B(100,0) -----East St---- C(200,0)
                               |
                            South St
                               |
                            E(100,-60)
"""

from __future__ import annotations

import networkx as nx

from navpdr.geo import LocalFrame
from navpdr.network.walknetwork import WalkNetwork

LAT0, LON0 = 35.0, 135.95
FRAME = LocalFrame(LAT0, LON0)
XY = {1: (0.0, 0.0), 2: (100.0, 0.0), 3: (200.0, 0.0), 4: (100.0, 100.0), 5: (100.0, -60.0), 6: (200.0, 100.0),
      7: (0.0, 100.0)}  # fmt: skip
EDGES = [(1, 2, "East St"), (2, 3, "East St"), (2, 4, "五条通"), (2, 5, "South St"), (4, 6, "Top St"),
         (3, 6, "Side St"), (7, 4, "Top St W")]  # fmt: skip


def network() -> WalkNetwork:
    """The graph above as a WalkNetwork (frame FRAME)."""
    g = nx.MultiDiGraph()
    g.graph["crs"] = "epsg:4326"
    for n, (e, nn) in XY.items():
        lat, lon = FRAME.to_latlon(e, nn)
        g.add_node(n, y=float(lat), x=float(lon))
    for k, (a, b, name) in enumerate(EDGES):
        for u, v in ((a, b), (b, a)):
            g.add_edge(u, v, name=name, highway="residential", osmid=100 + k)
    return WalkNetwork.from_graph(g, frame=FRAME)


def latlon(e_m: float, n_m: float) -> tuple[float, float]:
    """Degrees of the frame point (e_m, n_m)."""
    lat, lon = FRAME.to_latlon(e_m, n_m)
    return float(lat), float(lon)


def at(net: WalkNetwork, e_m: float, n_m: float) -> tuple[int, float]:
    """(edge, offset from its u end) of the graph point nearest (e_m, n_m)."""
    edge, _ = net.nearest_edges([[e_m, n_m]])
    off, _ = net.locate([[e_m, n_m]], edge)
    return int(edge[0]), float(off[0])

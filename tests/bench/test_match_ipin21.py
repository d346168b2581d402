from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from bench.match_ipin21 import path_lengths
from tests.matching.nets import grid_network


def test_path_lengths_show_a_graph_corner_longer_than_the_walked_curve() -> None:
    # a walker rounds the corner at (80, 0) m on a quarter circle of radius 5 m; the graph squares it off
    net = grid_network(nx_=3, ny=3)
    phi = np.radians(np.arange(0.0, 90.01, 0.5))
    xy = np.column_stack([75.0 + 5.0 * np.sin(phi), 5.0 - 5.0 * np.cos(phi)])
    lat, lon = net.to_latlon(xy)
    t = np.arange(phi.size, dtype=float)
    ref = SimpleNamespace(t_s=t, lat_deg=lat, lon_deg=lon)
    along = np.r_[np.linspace(75.0, 80.0, 50), np.full(50, 80.0)], np.r_[np.zeros(50), np.linspace(0.0, 5.0, 50)]
    mlat, mlon = net.to_latlon(np.column_stack(along))
    out = path_lengths(net, ref, SimpleNamespace(lat_deg=mlat, lon_deg=mlon), t)
    assert out["truth_m"] == pytest.approx(2.5 * np.pi, rel=1e-4)
    # snapped: 5 sin 45° along each street plus the jump across the corner's diagonal
    half = 5.0 * np.sin(np.pi / 4)
    assert out["snapped_m"] == pytest.approx(2 * half + np.sqrt(2) * (5.0 - half), abs=0.05)
    assert out["matched_m"] == pytest.approx(10.0, rel=1e-6)

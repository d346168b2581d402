"""Fixtures shared by the matcher's tests: the 5 × 5 street grid at 80 m (``tests.matching.nets.grid_network``)
and its matching graph, built once per module."""

from __future__ import annotations

import pytest

from navpdr.matching.graph import MatchGraph
from tests.matching.nets import grid_network


@pytest.fixture(scope="module")
def net():  # type: ignore[no-untyped-def]
    return grid_network()


@pytest.fixture(scope="module")
def g(net) -> MatchGraph:  # type: ignore[no-untyped-def]
    return MatchGraph.from_network(net)

"""Guidance on simulated shortest-route walks replayed through a live session (bench.guidance_eval's walks):
a detour off the route raises off_route soon after the walker leaves it and re-routes from off the old
route; the same kind of walk followed to the end raises none."""

from __future__ import annotations

import pytest

from .conftest import ROOT


def _replay(kind: str, seed: int) -> tuple[object, object]:
    pytest.importorskip("networkx")
    import bench.guidance_eval as ge

    if not (ROOT / "maps" / "hieizan.graphml").is_file():
        pytest.skip("maps/hieizan.graphml is not in the checkout")
    return ge.run_walk((kind, "hieizan", seed, False, "stream")), ge


def test_detour_raises_off_route_within_10_steps_and_reroutes() -> None:
    """hieizan, seed 61503 (flat phone, GNSS lost after 60 s; the --seed 1 set the guide's constants were
    chosen on): the walker takes another exit at a decision node 120+ m along the route."""
    o, _ = _replay("detour", 61503)
    assert o.false_alarms == 0  # type: ignore[attr-defined]
    assert o.delay_steps is not None and o.delay_steps <= 10  # type: ignore[attr-defined]
    assert o.reroutes >= 1  # type: ignore[attr-defined]


def test_followed_route_raises_no_off_route() -> None:
    """hieizan, seed 61002 (flat phone): the shortest route walked to its end, every instruction reached
    announced before its node."""
    o, _ = _replay("follow", 61002)
    assert o.false_alarms == 0 and o.reroutes == 0  # type: ignore[attr-defined]
    assert o.reached >= 1 and o.early == o.reached  # type: ignore[attr-defined]

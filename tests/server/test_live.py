"""The live session without HTTP: replaying the same batches gives the same states (what a restart relies on)."""

from __future__ import annotations

from .conftest import MAP


def test_replay_is_deterministic(batches: list[bytes]) -> None:
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession, parse_batch

    net = WalkNetwork.load(MAP)
    parts = [parse_batch(b) for b in batches[:150]]  # through the GNSS loss at 60 s and the calibration's freeze
    states = []
    for _ in range(2):
        live = LiveSession("s", net, (34.9885643, 135.9661031))
        states.append([live.feed(seq, b) for seq, b in enumerate(parts)])
        assert live.pdr is not None and live.pdr.frozen and live.pdr.cal.fits >= 5
    assert states[0] == states[1]

"""Over real HTTP: the shipped walk replayed in 1 s batches against `navpdr serve`.

The live state's decisions must equal `navpdr match --online` on the same file node for node and class for
class. They are not compared field for field: the live session steps through the causal stream PDR
(navpdr.pdr.stream), the CLI through the batch fusion PDR, so step numbers, times and confidences differ a
little (see docs/server.md). DELETE matches the whole stored walk offline and must equal `navpdr match --json`
exactly.
"""

from __future__ import annotations

import contextlib
import json
import threading
from typing import Any

import httpx
import pytest

from .conftest import MAP, WALK, Served, new_session


@pytest.fixture(scope="module")
def offline() -> tuple[dict[str, Any], dict[str, Any]]:
    """(navpdr match --online --json, navpdr match --json) of the shipped walk, in-process."""
    from navpdr._io import json_ready
    from navpdr.matching import MatchConfig, match_walk
    from navpdr.matching.match import matching_pdr_config
    from navpdr.matching.online import match_walk_online
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    w, net = read_walk(WALK), WalkNetwork.load(MAP)
    pdr = matching_pdr_config("fusion", None, None)
    on, _ = match_walk_online(w, net, MatchConfig(seed=0), pdr)
    off, _ = match_walk(w, net, MatchConfig(seed=0), pdr)
    return json_ready(on.to_json()), json.loads(json.dumps(json_ready(off.to_json())))


@pytest.fixture(scope="module")
def replayed(server: Served, batches: list[bytes]) -> dict[str, Any]:
    """Replay the walk in one session with a destination (the walk's last reference position), a WebSocket
    client listening; the states answered, the states pushed, the view and the DELETE answer."""
    from websockets.sync.client import connect

    from navpdr.walk import read_walk

    ref = read_walk(WALK).ref
    assert ref is not None
    dest = [float(ref.lat_deg[-1]), float(ref.lon_deg[-1])]
    sid, auth = new_session(server.url, destination=dest)
    token = auth["Authorization"].split()[1]
    pushed: list[dict[str, Any]] = []
    stack = contextlib.ExitStack()  # the stream stays open for the whole replay, closed at the end
    ws = stack.enter_context(connect(f"ws://127.0.0.1:{server.port}/v1/sessions/{sid}/stream?token={token}"))

    def listen() -> None:
        try:
            for msg in ws:
                pushed.append(json.loads(msg))
        except Exception:  # closed when the session is deleted
            pass

    th = threading.Thread(target=listen, daemon=True)
    th.start()
    states = []
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as c:
        for seq, body in enumerate(batches):
            r = c.post(f"/v1/sessions/{sid}/samples", params={"seq": seq}, content=body,
                       headers={"Content-Type": "text/csv"})  # fmt: skip
            assert r.status_code == 200, r.text
            states.append(r.json())
        got = c.get(f"/v1/sessions/{sid}").json()
        view_url = f"{server.url}/v1/sessions/{sid}/view?token={token}"
        view_data = c.get(f"/v1/sessions/{sid}/view-data", params={"token": token}).json()
        shot = None
        try:
            from tests.browser import dump_dom, screenshot

            shot = (screenshot(view_url, server.data_dir.parent / "view.png"), dump_dom(view_url))
        except pytest.skip.Exception as exc:
            shot = str(exc)
        deleted = c.delete(f"/v1/sessions/{sid}")
        after = c.get(f"/v1/sessions/{sid}")
    th.join(timeout=10)
    stack.close()
    return {"states": states, "pushed": pushed, "get": got, "deleted": deleted, "after": after, "view": view_data,
            "shot": shot, "sid": sid}  # fmt: skip


def test_live_decisions_equal_navpdr_match_online(
    replayed: dict[str, Any], offline: tuple[dict[str, Any], Any]
) -> None:
    online, _ = offline
    final = replayed["states"][-1]
    live = [(d["node"], d["turn"], d["onto_street"]) for d in final["decisions"]]
    want = [(d["node"], d["turn"], d["onto_street"]) for d in online["decisions"]]
    assert live == want and len(live) == 6
    for a, b in zip(final["decisions"], online["decisions"], strict=True):
        # turns are pinned by the change of heading: the same time within 3 s; a node passed straight on is
        # placed by the distance walked, which the stream PDR's one GNSS-fitted step length gets a few % off
        assert abs(a["t"] - b["t"]) < (15.0 if a["turn"] == "straight" else 3.0), (a, b)


def test_states_answered_pushed_and_read_agree(replayed: dict[str, Any], batches: list[bytes]) -> None:
    states = replayed["states"]
    assert [s["seq"] for s in states] == list(range(len(batches)))
    assert replayed["get"] == states[-1]
    assert replayed["pushed"][0]["seq"] == -1  # the state on connecting, then one per batch
    assert [s["seq"] for s in replayed["pushed"][1:]] == list(range(len(batches)))
    final = states[-1]
    assert final["steps"] > 1100 and final["street"] and final["position"]["lat"] > 34
    assert set(final) == {"session_id", "seq", "t_s", "steps", "position", "street", "heading_deg", "confidence",
                          "decisions", "guidance", "warnings"}  # fmt: skip


def test_worker_processes_answer_what_an_in_process_session_does(
    replayed: dict[str, Any], batches: list[bytes]
) -> None:
    """The server's worker process gives, batch for batch, the states a LiveSession fed the same batches in
    this process gives: sharding the sessions over processes changes nothing."""
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import LiveSession, parse_batch
    from navpdr.walk import read_walk

    ref = read_walk(WALK).ref
    assert ref is not None
    live = LiveSession(replayed["sid"], WalkNetwork.load(MAP), (float(ref.lat_deg[-1]), float(ref.lon_deg[-1])))
    here = [json.loads(json.dumps(live.feed(seq, parse_batch(b)))) for seq, b in enumerate(batches)]
    assert here == replayed["states"]


def test_guidance_announces_every_node_before_it_and_arrives(replayed: dict[str, Any]) -> None:
    states = replayed["states"]
    g = [s["guidance"] for s in states if s["guidance"] is not None]
    assert g and not any(x["off_route"] for x in g)  # the walker follows the planned route
    assert g[-1]["arrived"] and g[-1]["remaining_m"] == 0.0
    announced: dict[int, int] = {}
    for k, s in enumerate(states):
        nxt = s["guidance"] and s["guidance"]["next"]
        if nxt and nxt["node"] is not None:
            announced.setdefault(nxt["node"], k)
    for d in states[-1]["decisions"]:
        passed = next(k for k, s in enumerate(states) if any(x["node"] == d["node"] for x in s["decisions"]))
        assert d["node"] in announced and announced[d["node"]] < passed


def test_delete_is_navpdr_match_json_and_closes(replayed: dict[str, Any], offline: tuple[Any, dict[str, Any]]) -> None:
    _, whole = offline
    r = replayed["deleted"]
    assert r.status_code == 200, r.text
    assert r.json() == whole
    assert replayed["after"].status_code == 410 and "closed" in replayed["after"].json()["error"]


def test_view_draws_the_path(replayed: dict[str, Any]) -> None:
    v = replayed["view"]
    assert len(v["matched"]) > 1000 and len(v["raw"]) > 1000 and v["graph"] and v["route"]
    shot = replayed["shot"]
    if isinstance(shot, str):
        pytest.skip(shot)
    png, dom = shot
    assert 'data-drawn="' in dom and 'id="matched" points="' in dom
    import numpy as np
    from PIL import Image

    px = np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3).astype(int)
    r, g, b = px[:, 0], px[:, 1], px[:, 2]
    red = int(((r > 200) & (g < 60) & (b < 60)).sum())  # the matched path, #e00000
    orange = int(((r > 230) & (g > 120) & (g < 180) & (b < 40)).sum())  # the raw track
    assert red > 500 and orange > 100

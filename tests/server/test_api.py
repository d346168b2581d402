"""Over real HTTP: every bad input gets its 4xx and `{"error": ...}` and leaves the session unchanged; tokens;
two isolated sessions; a WebSocket client that drops; a full server; idle sessions closed."""

from __future__ import annotations

import socket
import time

import httpx
import pytest

from .conftest import Served, new_session


def _post(c: httpx.Client, sid: str, seq: object, body: bytes, **headers: str) -> httpx.Response:
    return c.post(f"/v1/sessions/{sid}/samples", params={"seq": seq}, content=body, headers=headers)


def test_healthz_and_route(server: Served) -> None:
    assert httpx.get(server.url + "/healthz").json() == {"status": "ok", "maps": ["kusatsu"], "sessions": 0} | {
        "sessions": httpx.get(server.url + "/healthz").json()["sessions"]
    }
    r = httpx.get(server.url + "/v1/route", params={"map": "kusatsu", "from": "34.98,135.96", "to": "34.99,135.965"})
    assert r.status_code == 200
    j = r.json()
    assert j["distance_m"] > 0 and len(j["path"]) > 2
    assert all({"distance_m", "turn", "onto_street", "text", "lat", "lon"} <= set(i) for i in j["instructions"])
    for params, code in [({"map": "nope", "from": "1,2", "to": "1,2"}, 422), ({"map": "kusatsu", "from": "x"}, 422),
                         ({"map": "kusatsu", "from": "0,0", "to": "34.99,135.965"}, 422)]:  # fmt: skip
        r = httpx.get(server.url + "/v1/route", params=params)
        assert r.status_code == code and r.json()["error"]


def test_bad_inputs_leave_the_session_unchanged(server: Served, batches: list[bytes]) -> None:
    sid, auth = new_session(server.url)
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as c:
        for seq in range(3):
            assert _post(c, sid, seq, batches[seq]).status_code == 200
        before = c.get(f"/v1/sessions/{sid}").json()
        header = batches[1].split(b"\n", 1)[0]
        bad = {
            "garbage": b"\x00\xff not csv at all",
            "empty": b"",
            "no header": batches[3].split(b"\n", 1)[1],
            "unknown column": b"t,ax,ay,az,bogus\n3.5,0,0,9.8,1\n",
            "not a number": header + b"\n3.5,abc" + b"," * (header.count(b",") - 1) + b"\n",
            "back in time": batches[1],
            "units in g": b"t,ax,ay,az\n3.50,0.01,0.02,1.0\n3.52,0.01,0.02,1.0\n",
        }
        for what, body in bad.items():
            r = _post(c, sid, 3, body)
            assert r.status_code == 422, (what, r.text)
            assert isinstance(r.json()["error"], str) and r.json()["error"], what
            assert "Traceback" not in r.text
        assert c.get(f"/v1/sessions/{sid}").json() == before
        # a gap: 409 with the expected seq; not a number: 422
        r = _post(c, sid, 7, batches[3])
        assert r.status_code == 409 and r.json()["expected_seq"] == 3
        assert _post(c, sid, "x", batches[3]).status_code == 422
        assert _post(c, sid, -1, batches[3]).status_code == 422
        # the same seq again: the same state, nothing changes
        r1 = _post(c, sid, 3, batches[3])
        r2 = _post(c, sid, 3, batches[3])
        r_old = _post(c, sid, 1, batches[1])
        assert r1.status_code == r2.status_code == 200 and r1.json() == r2.json()
        assert "work;dur=" in r1.headers["server-timing"]
        assert r_old.json()["seq"] == 1
        assert c.get(f"/v1/sessions/{sid}").json() == r1.json()
        # too large: 413
        big = header + b"\n" + b"9.0,0,0,9.8\n" * (5 * 1024 * 1024 // 11 + 10)
        r = _post(c, sid, 4, big)
        assert r.status_code == 413 and "limit" in r.json()["error"]
        assert _post(c, sid, 4, batches[4]).json()["seq"] == 4


def _fixes_only(batch: bytes) -> bytes:
    """``batch`` with its accelerometer rows taken out: its header and its GNSS rows only."""
    lines = batch.decode().split("\n")
    k = next(i for i, line in enumerate(lines) if line.startswith("t,"))
    rows = [r for r in lines[k + 1 :] if r and r.split(",")[1] == "" and r.split(",")[10] != ""]
    assert rows, "the batch has no GNSS row"
    return "\n".join([*lines[: k + 1], *rows, ""]).encode()


def test_a_batch_of_gnss_fixes_only_is_taken(server: Served, batches: list[bytes]) -> None:
    # a second in which the phone sent only a fix (its accelerometer paused): a well-formed batch, not a 422
    sid, auth = new_session(server.url)
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as c:
        for seq in range(3):
            assert _post(c, sid, seq, batches[seq]).status_code == 200
        r = _post(c, sid, 3, _fixes_only(batches[3]))
        assert r.status_code == 200, r.text
        assert r.json()["seq"] == 3 and r.json()["t_s"] >= 3.0
        for seq in range(4, 40):
            assert _post(c, sid, seq, batches[seq]).status_code == 200
        assert c.get(f"/v1/sessions/{sid}").json()["seq"] == 39
        done = c.delete(f"/v1/sessions/{sid}")
        assert done.status_code == 200 and "decisions" in done.json(), done.text
    # a session of fixes only has nothing to match: 422 with the reason, not a 500
    sid, auth = new_session(server.url)
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as c:
        assert _post(c, sid, 0, _fixes_only(batches[3])).status_code == 200
        r = c.delete(f"/v1/sessions/{sid}")
        assert r.status_code == 422 and "no accelerometer samples" in r.json()["error"], r.text
    # a whole walk must hold accelerometer rows
    r = httpx.post(server.url + "/v1/match", params={"map": "kusatsu"}, content=_fixes_only(batches[3]), timeout=60)
    assert r.status_code == 422 and "no accelerometer samples" in r.json()["error"], r.text


def test_tokens_and_isolation(server: Served, batches: list[bytes]) -> None:
    a, auth_a = new_session(server.url)
    b, auth_b = new_session(server.url)
    with httpx.Client(base_url=server.url, timeout=60) as c:
        assert _post(c, a, 0, batches[0], **auth_a).status_code == 200
        for headers in ({}, auth_b, {"Authorization": "Bearer nope"}, {"Authorization": auth_a["Authorization"][7:]}):
            for r in (_post(c, a, 1, batches[1], **headers), c.get(f"/v1/sessions/{a}", headers=headers),
                      c.delete(f"/v1/sessions/{a}", headers=headers)):  # fmt: skip
                assert r.status_code == 401 and "token" in r.json()["error"]
        sa, sb = c.get(f"/v1/sessions/{a}", headers=auth_a).json(), c.get(f"/v1/sessions/{b}", headers=auth_b).json()
        assert sa["seq"] == 0 and sb["seq"] == -1 and sa["session_id"] == a and sb["session_id"] == b
        assert _post(c, b, 0, batches[0], **auth_b).json()["seq"] == 0  # b starts at 0 whatever a did
        assert c.get("/v1/sessions/0000000000000000", headers=auth_a).status_code == 404
        view = c.get(f"/v1/sessions/{a}/view", params={"token": "nope"})
        assert view.status_code == 401
        bad_spec = c.post("/v1/sessions", json={"map": "kusatsu", "destination": [0, 0]})
        assert bad_spec.status_code == 422 and "map" in bad_spec.json()["error"]
        assert c.post("/v1/sessions", json={"map": "elsewhere"}).status_code == 422
        assert c.post("/v1/sessions", json=[1, 2]).status_code == 422


def test_a_dropped_websocket_client_does_not_hurt(server: Served, batches: list[bytes]) -> None:
    from websockets.sync.client import connect

    sid, auth = new_session(server.url)
    token = auth["Authorization"].split()[1]
    with pytest.raises(Exception):  # noqa: B017 -- a wrong token: the handshake is refused
        with connect(f"ws://127.0.0.1:{server.port}/v1/sessions/{sid}/stream?token=nope") as ws:
            ws.recv(timeout=5)
    with connect(f"ws://127.0.0.1:{server.port}/v1/sessions/{sid}/stream?token={token}") as ws:
        assert ws.recv(timeout=10)
        ws.socket.shutdown(socket.SHUT_RDWR)  # drop it: no close frame
        ws.socket.close()
    with httpx.Client(base_url=server.url, headers=auth, timeout=60) as c:
        for seq in range(5):
            assert _post(c, sid, seq, batches[seq]).status_code == 200
        with connect(f"ws://127.0.0.1:{server.port}/v1/sessions/{sid}/stream?token={token}") as ws2:
            import json

            assert json.loads(ws2.recv(timeout=10))["seq"] == 4  # the current state on connecting
            assert _post(c, sid, 5, batches[5]).status_code == 200
            assert json.loads(ws2.recv(timeout=10))["seq"] == 5
    assert httpx.get(server.url + "/healthz").status_code == 200


def test_whole_walk_match(server: Served, batches: list[bytes]) -> None:
    from navpdr._io import json_ready
    from navpdr.matching import MatchConfig, match_walk
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.server.live import parse_batch

    from .conftest import MAP

    head = batches[0].decode()
    body = (head + "".join(b.decode().split("\n", 1)[1] for b in batches[1:120])).encode()
    r = httpx.post(server.url + "/v1/match", params={"map": "kusatsu"}, content=body, timeout=120)
    assert r.status_code == 200, r.text
    res, _ = match_walk(parse_batch(body), WalkNetwork.load(MAP), MatchConfig(seed=0), matching_pdr_config())
    import json

    assert r.json() == json.loads(json.dumps(json_ready(res.to_json())))
    r = httpx.post(server.url + "/v1/match", params={"map": "kusatsu"}, content=b"t,ax\n1,2\n")
    assert r.status_code == 422 and "missing required column" in r.json()["error"]


def _longer(walk_csv: str, times: int) -> str:
    """The walk CSV ``walk_csv`` walked ``times`` times over: its data rows repeated with the time shifted past
    the previous copy's end, GNSS and reference columns left empty after the first copy."""
    lines = walk_csv.splitlines()
    head_n = next(i for i, line in enumerate(lines) if line.startswith("t,")) + 1
    head, rows = lines[:head_n], lines[head_n:]
    cols = head[-1].split(",")
    blank = [i for i, c in enumerate(cols) if c in ("lat", "lon", "acc_m") or c.startswith("ref_")]
    period = float(rows[-1].split(",", 1)[0]) + 0.02
    out = list(rows)
    for k in range(1, times):
        for row in rows:
            f = row.split(",")
            f[0] = f"{float(f[0]) + k * period:.2f}"
            for i in blank:
                f[i] = ""
            out.append(",".join(f))
    return "\n".join(head + out) + "\n"


def test_whole_walk_matches_do_not_block_other_sessions(server: Served, batches: list[bytes]) -> None:
    """Three whole-walk matches of the shipped walk walked three times over (several seconds of work each, so
    that they outlast the session's batches on any machine; more than the HTTP process's two threads) are in
    flight while a new session is created and sent ten batches: every one of those answers arrives before any
    match's. (Before i21e the matches ran in the HTTP process's thread pool, which also stores a new session,
    so the session waited for a match to finish.)"""
    import threading

    from .conftest import WALK

    walk = _longer(WALK.read_text(), 3).encode()
    done: list[str] = []
    lock = threading.Lock()

    def match() -> None:
        r = httpx.post(server.url + "/v1/match", params={"map": "kusatsu"}, content=walk, timeout=600)
        with lock:
            done.append(f"match {r.status_code}")

    threads = [threading.Thread(target=match) for _ in range(3)]
    for t in threads:
        t.start()
    time.sleep(0.5)  # the bodies are up and the matches under way
    sid, auth = new_session(server.url)
    with httpx.Client(base_url=server.url, headers=auth, timeout=120) as c:
        for seq in range(10):
            r = _post(c, sid, seq, batches[seq])
            with lock:
                done.append(f"batch {r.status_code}")
    for t in threads:
        t.join(600)
    assert done[:10] == ["batch 200"] * 10, done
    assert sorted(done[10:]) == ["match 200"] * 3, done


def test_full_server_and_idle_sessions(tmp_path_factory: pytest.TempPathFactory, needs_files: None) -> None:
    s = Served(tmp_path_factory.mktemp("small") / "data", "--max-sessions", "2", "--idle-timeout", "5").start()
    try:
        a, auth = new_session(s.url)
        new_session(s.url)
        r = httpx.post(s.url + "/v1/sessions", json={"map": "kusatsu"})
        assert r.status_code == 503 and "full" in r.json()["error"]
        time.sleep(9.0)  # idle for 5 s, swept every 1.25 s (not polled: a read counts as use)
        assert httpx.get(f"{s.url}/v1/sessions/{a}", headers=auth).status_code == 410  # closed, data kept
        new_session(s.url)  # room again
    finally:
        s.stop()
    assert "Traceback" not in s.errors_logged()

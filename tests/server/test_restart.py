"""Over real HTTP: kill -9 the server mid-walk, restart it on the same data folder: every accepted batch is
there, open sessions resume with the same state, and carry on as if nothing had happened."""

from __future__ import annotations

import httpx
import pytest

from .conftest import Served, new_session

N1, N2 = 60, 120  # batches before the kill, and in all


def _post(c: httpx.Client, sid: str, seq: int, body: bytes) -> httpx.Response:
    return c.post(f"/v1/sessions/{sid}/samples", params={"seq": seq}, content=body)


def test_kill_and_restart_loses_no_accepted_batch(
    tmp_path_factory: pytest.TempPathFactory, batches: list[bytes], needs_files: None
) -> None:
    s = Served(tmp_path_factory.mktemp("restart") / "data").start()
    try:
        a, auth_a = new_session(s.url, destination=[34.9885643, 135.9661031])
        b, auth_b = new_session(s.url, destination=[34.9885643, 135.9661031])
        with httpx.Client(base_url=s.url, headers=auth_a, timeout=60) as c:
            for seq in range(N1):
                assert _post(c, a, seq, batches[seq]).status_code == 200
            before = c.get(f"/v1/sessions/{a}").json()
        s.kill()  # SIGKILL right after the last answer
        s.start()
        with httpx.Client(base_url=s.url, headers=auth_a, timeout=60) as c:
            assert c.get(f"/v1/sessions/{a}").json() == before  # the same state, from the store
            r = _post(c, a, N1 + 5, batches[N1 + 5])
            assert r.status_code == 409 and r.json()["expected_seq"] == N1
            assert _post(c, a, N1 - 1, batches[N1 - 1]).json() == before  # a retry of the last batch
            for seq in range(N1, N2):
                assert _post(c, a, seq, batches[seq]).status_code == 200
            after_a = c.get(f"/v1/sessions/{a}").json()
        with httpx.Client(base_url=s.url, headers=auth_b, timeout=60) as c:  # the same walk, never interrupted
            assert c.get(f"/v1/sessions/{b}").json()["seq"] == -1
            for seq in range(N2):
                assert _post(c, b, seq, batches[seq]).status_code == 200
            after_b = c.get(f"/v1/sessions/{b}").json()
        assert after_a["seq"] == N2 - 1 and after_a["steps"] > 100 and after_a["position"] is not None
        assert {**after_a, "session_id": b} == after_b
    finally:
        s.stop()
    assert "Traceback" not in s.errors_logged()


def _workers(pid: int) -> list[int]:
    """The server's live worker processes: its children but multiprocessing's resource tracker, and but a
    killed worker not yet reaped (a zombie until its shard's next request replaces it)."""
    from pathlib import Path

    kids = [int(c) for task in Path(f"/proc/{pid}/task").glob("*/children") for c in task.read_text().split()]
    alive = []
    for k in kids:
        try:
            state = Path(f"/proc/{k}/stat").read_text().rsplit(")", 1)[1].split()[0]
            cmdline = Path(f"/proc/{k}/cmdline").read_bytes()
        except FileNotFoundError:  # reaped meanwhile
            continue
        if state != "Z" and b"resource_tracker" not in cmdline:
            alive.append(k)
    return alive


def test_a_killed_worker_process_is_replaced_and_the_session_carries_on(
    tmp_path_factory: pytest.TempPathFactory, batches: list[bytes], needs_files: None
) -> None:
    """SIGKILL every worker process mid-walk: the next batch is answered (by a new worker that rebuilds the
    session from the store), never with a 500, and the session ends as one that was never interrupted."""
    import os
    import signal
    from pathlib import Path

    if not Path("/proc/self/task").is_dir():
        pytest.skip("needs Linux /proc to find the worker processes")
    s = Served(tmp_path_factory.mktemp("workers") / "data", "--workers", "2").start()
    try:
        assert s.proc is not None
        a, auth_a = new_session(s.url)
        b, auth_b = new_session(s.url)
        with httpx.Client(base_url=s.url, headers=auth_a, timeout=120) as c:
            for seq in range(40):
                assert _post(c, a, seq, batches[seq]).status_code == 200
            old = _workers(s.proc.pid)
            assert len(old) == 2
            for pid in old:
                os.kill(pid, signal.SIGKILL)
            for seq in range(40, 80):
                r = _post(c, a, seq, batches[seq])
                assert r.status_code in (200, 503), r.text
                if r.status_code == 503:  # the worker stopped while it had this batch: send it again
                    assert _post(c, a, seq, batches[seq]).status_code == 200
            after_a = c.get(f"/v1/sessions/{a}").json()
            assert set(_workers(s.proc.pid)).isdisjoint(old)
        with httpx.Client(base_url=s.url, headers=auth_b, timeout=120) as c:
            for seq in range(80):
                assert _post(c, b, seq, batches[seq]).status_code == 200
            after_b = c.get(f"/v1/sessions/{b}").json()
        assert after_a["seq"] == 79 and after_a["steps"] > 50
        assert {**after_a, "session_id": b} == after_b
    finally:
        s.stop()

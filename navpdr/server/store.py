"""The server's embedded store: one SQLite database (WAL) in the data directory.

Tables: ``sessions`` (id, SHA-256 of the token, map name, destination, status ``open``/``closed``/``expired``,
created/last-seen Unix seconds, the next expected batch number) and ``batches`` (session, seq, the batch as
received, the state answered for it, received at). A batch and the session's next expected seq are written
in one transaction, committed before the answer goes out; with WAL and ``synchronous=NORMAL`` a committed
transaction survives the server process being killed (an OS crash or power loss may lose the last few).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY,
    token_sha256 TEXT NOT NULL,
    map TEXT NOT NULL,
    destination TEXT,
    status TEXT NOT NULL DEFAULT 'open',
    created_s REAL NOT NULL,
    last_seen_s REAL NOT NULL,
    next_seq INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS batches (
    session_id TEXT NOT NULL REFERENCES sessions(id),
    seq INTEGER NOT NULL,
    body BLOB NOT NULL,
    state TEXT NOT NULL,
    received_s REAL NOT NULL,
    PRIMARY KEY (session_id, seq)
);
"""


def state_json(state: dict[str, Any]) -> str:
    """A state as the JSON text answered and stored (compact, UTF-8 as is, no NaN: ValueError)."""
    return json.dumps(state, ensure_ascii=False, allow_nan=False, separators=(",", ":"))


@dataclass(frozen=True)
class SessionRow:
    """A stored session (``destination`` (lat, lon) degrees or None)."""

    id: str
    token_sha256: str
    map: str
    destination: tuple[float, float] | None
    status: str
    created_s: float
    last_seen_s: float
    next_seq: int


class Store:
    """The SQLite store at ``data_dir / "navpdr.sqlite3"`` (the folder is created); thread-safe."""

    def __init__(self, data_dir: Path) -> None:
        data_dir.mkdir(parents=True, exist_ok=True)
        self.path = data_dir / "navpdr.sqlite3"
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._lock = threading.Lock()
        with self._lock:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            self._db.executescript(SCHEMA)

    def close(self) -> None:
        """Close the database."""
        with self._lock:
            self._db.close()

    def create_session(self, sid: str, token_sha256: str, map_name: str, dest: tuple[float, float] | None) -> None:
        """Record a new open session."""
        now = time.time()
        with self._lock:
            self._db.execute(
                "INSERT INTO sessions (id, token_sha256, map, destination, created_s, last_seen_s) "
                "VALUES (?,?,?,?,?,?)",
                (sid, token_sha256, map_name, None if dest is None else json.dumps(list(dest)), now, now),
            )

    def add_batch(self, sid: str, seq: int, body: bytes, state: dict[str, Any] | str) -> None:
        """Store batch ``seq`` and the state answered for it (a dict, or its JSON text), and move the session's
        next seq on (one transaction)."""
        text = state if isinstance(state, str) else state_json(state)
        now = time.time()
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute(
                    "INSERT INTO batches (session_id, seq, body, state, received_s) VALUES (?,?,?,?,?)",
                    (sid, seq, body, text, now),
                )
                self._db.execute("UPDATE sessions SET next_seq = ?, last_seen_s = ? WHERE id = ?", (seq + 1, now, sid))
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise

    def batch_state(self, sid: str, seq: int) -> dict[str, Any] | None:
        """The state answered for batch ``seq``, or None."""
        text = self.batch_state_json(sid, seq)
        return None if text is None else dict(json.loads(text))

    def batch_state_json(self, sid: str, seq: int) -> str | None:
        """The state answered for batch ``seq`` as its JSON text, or None."""
        with self._lock:
            row = self._db.execute("SELECT state FROM batches WHERE session_id = ? AND seq = ?", (sid, seq)).fetchone()
        return None if row is None else str(row[0])

    def batches(self, sid: str) -> Iterator[tuple[int, bytes]]:
        """Every stored batch of the session, in order: (seq, body)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, body FROM batches WHERE session_id = ? ORDER BY seq", (sid,)
            ).fetchall()
        for seq, body in rows:
            yield int(seq), bytes(body)

    def sessions(self, status: str = "open") -> list[SessionRow]:
        """Sessions with ``status``."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, token_sha256, map, destination, status, created_s, last_seen_s, next_seq FROM sessions "
                "WHERE status = ?",
                (status,),
            ).fetchall()
        out = []
        for r in rows:
            dest = None if r[3] is None else json.loads(r[3])
            out.append(SessionRow(r[0], r[1], r[2], None if dest is None else (float(dest[0]), float(dest[1])), r[4],
                                  float(r[5]), float(r[6]), int(r[7])))  # fmt: skip
        return out

    def touch(self, sid: str) -> None:
        """The session was used now."""
        with self._lock:
            self._db.execute("UPDATE sessions SET last_seen_s = ? WHERE id = ?", (time.time(), sid))

    def set_status(self, sid: str, status: str) -> None:
        """Close (``closed``) or expire (``expired``) a session; its batches are kept."""
        with self._lock:
            self._db.execute("UPDATE sessions SET status = ?, last_seen_s = ? WHERE id = ?", (status, time.time(), sid))

"""Live sessions sharded over worker processes: each session lives in one process, chosen by its id.

The HTTP process (the event loop) only parses requests, routes them and answers; the live objects of a
session (stream PDR, online matcher, guide) live in worker process ``shard_of(id, n)``, which also stores each
batch in SQLite before it replies. Worker processes share no interpreter with the event loop, so a batch does
not wait for a GIL held by another session's work. A session that is not in its worker yet (a new one, after
a server restart, after a worker restart or after an unexpected error) is rebuilt there from its stored
batches, deterministically (see docs/server.md).

Whole-walk matching (``DELETE /v1/sessions/{id}``, ``POST /v1/match``: seconds of CPU) runs in the worker
processes too, on each worker's one *match thread*, so that it neither holds the HTTP process's interpreter
nor its thread pool, and the worker's own sessions' batches are still answered (by its main thread) while
a match runs. :meth:`Shards.match` gives each match to the worker with the fewest matches in hand.

Messages over each worker's pipe are ``(request id, op, args)`` and ``(request id, "ok", result)`` or
``(request id, "error", kind, message)`` with ``kind`` ``"navpdr"`` (a :class:`~navpdr.errors.NavpdrError`:
the input was wrong) or ``"unexpected"`` (logged with its traceback in the worker).
"""

from __future__ import annotations

import asyncio
import ctypes
import hashlib
import itertools
import logging
import multiprocessing
import multiprocessing.connection
import queue
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from navpdr._io import json_ready
from navpdr.errors import InputError, NavpdrError
from navpdr.matching import MatchConfig
from navpdr.network.walknetwork import WalkNetwork
from navpdr.server.live import LiveSession, merge_walks, parse_batch
from navpdr.server.store import Store, state_json
from navpdr.walk import Positions, Stream, Walk

log = logging.getLogger("navpdr.server")


class ShardError(Exception):
    """A worker's answer to a request that failed: ``kind`` ``navpdr`` (bad input) or ``unexpected`` (a bug,
    logged by the worker) or ``stopped`` (the worker process ended before answering)."""

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


def shard_of(session_id: str, n: int) -> int:
    """The worker (0..n-1) that owns ``session_id``: a stable hash (SHA-256), the same in every process and run."""
    return int.from_bytes(hashlib.sha256(session_id.encode()).digest()[:8], "big") % n


def warm(maps: dict[str, WalkNetwork], config: MatchConfig) -> None:
    """One short synthetic session per map (8 s of a walker bobbing at 1.8 Hz, GNSS at the map's first node):
    loads the matcher's compiled kernels, PROJ and the PDR's filters in this process before the first real
    session, so its first batches do not pay for them (0.2-0.7 s once per process)."""
    rate, dur = 50.0, 8.0
    t = np.arange(0.0, dur, 1.0 / rate)
    acc = np.stack([0.3 * np.ones_like(t), 0.2 * np.ones_like(t), 9.81 + 2.0 * np.sin(2 * np.pi * 1.8 * t)], 1)
    mag = np.tile([0.0, 30.0, -35.0], (t.size, 1))
    for name, net in maps.items():
        la, lo = net.to_latlon(net.node_xy[:1])
        fixes = np.arange(0.0, dur, 1.0)
        gnss = Positions(fixes, np.full(fixes.size, float(la[0])), np.full(fixes.size, float(lo[0])),
                         np.full(fixes.size, 5.0), "gnss")  # fmt: skip
        walk = Walk(acc=Stream(t, acc, "acc"), gyro=Stream(t, np.zeros_like(acc), "gyro"),
                    mag=Stream(t, mag, "mag"), gnss=gnss)  # fmt: skip
        live = LiveSession(f"warm-{name}", net, None, config)
        for k in range(int(dur)):
            live.feed(k, walk.window(float(k), float(k + 1)))


class ShardState:
    """What one worker process holds: the maps, its store connection and its sessions' live objects."""

    def __init__(self, maps: dict[str, WalkNetwork], store: Store, config: MatchConfig | None = None) -> None:
        self.maps, self.store = maps, store
        self.config = config or MatchConfig()
        self.live: dict[str, LiveSession] = {}

    def rebuild(self, sid: str, map_name: str, dest: tuple[float, float] | None) -> LiveSession:
        """The live session replayed from its stored batches (none for a new session)."""
        live = LiveSession(sid, self.maps[map_name], dest, self.config)
        for seq, body in self.store.batches(sid):
            batch = parse_batch(body)
            live.check(batch)
            live.feed(seq, batch)
        return live

    def _session(self, sid: str, map_name: str, dest: tuple[float, float] | None) -> LiveSession:
        live = self.live.get(sid)
        if live is None:
            live = self.live[sid] = self.rebuild(sid, map_name, dest)
        return live

    def batch(
        self, sid: str, map_name: str, dest: tuple[float, float] | None, seq: int, body: bytes
    ) -> tuple[str, dict[str, float]]:
        """Parse, check, feed, store: (the new state's JSON text, as answered and stored, and its timings in
        seconds: ``work`` and ``cpu`` the wall and thread-CPU time of it all, ``rebuild``, ``parse``, ``pdr``,
        ``match`` (with guidance) and ``store`` wall). NavpdrError (WalkFormatError) before anything changed."""
        t0, c0 = time.perf_counter(), time.thread_time()
        live = self._session(sid, map_name, dest)
        t1 = time.perf_counter()
        batch = parse_batch(body)
        live.check(batch)
        t2 = time.perf_counter()
        try:
            state = state_json(live.feed(seq, batch))
            t3 = time.perf_counter()
            self.store.add_batch(sid, seq, body, state)
        except BaseException:
            self.live.pop(sid, None)  # rebuilt from the store on the next batch: the session is as before this one
            raise
        t4 = time.perf_counter()
        timing = {"work": t4 - t0, "cpu": time.thread_time() - c0, "rebuild": t1 - t0, "parse": t2 - t1,
                  **live.timing, "store": t4 - t3}  # fmt: skip
        return state, timing

    def view(self, sid: str, map_name: str, dest: tuple[float, float] | None) -> dict[str, Any]:
        """The /view page's data of the session."""
        return self._session(sid, map_name, dest).view()

    def forget(self, sid: str) -> None:
        """Drop a closed or expired session's live objects (its data stays in the store)."""
        self.live.pop(sid, None)

    def match(self, map_name: str, walk_body: bytes | None, sid: str | None) -> dict[str, Any]:
        """``navpdr match --json`` of a whole walk: ``walk_body`` (walk-format CSV) or, when ``sid`` is given,
        that session's stored batches; InputError when the session has none (runs on the match thread; the
        store is thread-safe)."""
        from navpdr.matching import match_walk
        from navpdr.matching.match import matching_pdr_config

        if sid is not None:
            parts = [parse_batch(b) for _, b in self.store.batches(sid)]
            if not parts:
                raise InputError("the session has no batches: nothing to match")
            walk: Walk = merge_walks(parts)
        else:
            if walk_body is None:
                raise InputError("no walk to match: send walk-format CSV")
            walk = parse_batch(walk_body, part=False)
        res, _ = match_walk(walk, self.maps[map_name], MatchConfig(seed=0), matching_pdr_config("fusion", None, None))
        out: dict[str, Any] = json_ready(res.to_json())
        return out

    def handle(self, op: str, args: tuple[Any, ...]) -> Any:
        """Run request ``op`` (``batch``, ``view``, ``forget``, ``match``) with ``args``."""
        ops: dict[str, Callable[..., Any]] = {"batch": self.batch, "view": self.view, "forget": self.forget,
                                              "match": self.match}  # fmt: skip
        fn = ops[op]
        return fn(*args)


def _answer(state: ShardState, rid: int, op: str, args: tuple[Any, ...]) -> tuple[Any, ...]:
    """The reply to request ``rid``: ``(rid, "ok", result)`` or ``(rid, "error", kind, message)``."""
    try:
        return (rid, "ok", state.handle(op, args))
    except NavpdrError as exc:
        return (rid, "error", "navpdr", str(exc))
    except Exception as exc:
        log.exception("unexpected error in %s", op)
        return (rid, "error", "unexpected", f"{type(exc).__name__}: {exc}")


def _match_and_reply(state: ShardState, reply: Callable[[tuple[Any, ...]], None], rid: int,
                     args: tuple[Any, ...]) -> None:  # fmt: skip
    """On the match thread: match, then send the answer."""
    reply(_answer(state, rid, "match", args))


def _die_with_parent() -> None:
    """Linux: have the kernel stop this process when the server process dies (even by SIGKILL)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def worker_main(conn: multiprocessing.connection.Connection, maps: dict[str, Path], data_dir: Path) -> None:
    """A worker process: load the maps, warm up, say ``ready``, then answer requests until the pipe closes."""
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server process decides when workers stop
    logging.basicConfig(level=logging.WARNING, format="navpdr serve: worker: %(levelname)s %(message)s")
    nets = {name: WalkNetwork.load(path) for name, path in maps.items()}
    state = ShardState(nets, Store(data_dir))
    warm(nets, state.config)
    send_lock = threading.Lock()  # the main thread and the match thread both reply on the pipe

    def reply(msg: tuple[Any, ...]) -> None:
        with send_lock:
            try:
                conn.send(msg)
            except (OSError, ValueError):
                pass  # the server process has gone

    matcher = ThreadPoolExecutor(max_workers=1, thread_name_prefix="navpdr-match")
    try:
        reply(("ready",))
        while True:
            try:
                rid, op, args = conn.recv()
            except (EOFError, OSError):
                break
            if op == "stop":
                break
            if op == "match":  # seconds of work: on the match thread, so this loop keeps answering batches
                matcher.submit(_match_and_reply, state, reply, rid, args)
            else:
                reply(_answer(state, rid, op, args))
    finally:
        matcher.shutdown(wait=False, cancel_futures=True)
        state.store.close()


class Shard:
    """The server side of one worker process: requests go out through a sender thread (a 5 MB batch never
    blocks the event loop on a full pipe), answers come back through a reader thread onto the event loop."""

    _ids = itertools.count()

    def __init__(self, index: int, maps: dict[str, Path], data_dir: Path) -> None:
        self.index, self.maps, self.data_dir = index, maps, data_dir
        self.ready = threading.Event()
        self.lock = threading.Lock()
        self.pending: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Future[Any]]] = {}
        self.matching = 0  # whole-walk matches sent and not yet answered (on the event loop's thread only)
        self._start()

    def _start(self) -> None:
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=worker_main, args=(child, self.maps, self.data_dir),
                           name=f"navpdr-shard-{self.index}", daemon=True)  # fmt: skip
        proc.start()
        child.close()
        outbox: queue.SimpleQueue[tuple[Any, ...] | None] = queue.SimpleQueue()
        with self.lock:  # a request still waiting on the previous worker will get no answer from it
            gone = self.pending
            self.proc, self.conn, self.outbox, self.pending, self.alive = proc, parent, outbox, {}, True
        _fail(gone)
        threading.Thread(target=self._send_loop, args=(parent, outbox), daemon=True).start()
        threading.Thread(target=self._read_loop, args=(parent, proc), daemon=True).start()

    def _send_loop(self, conn: multiprocessing.connection.Connection, outbox: queue.SimpleQueue[Any]) -> None:
        while (msg := outbox.get()) is not None:
            try:
                conn.send(msg)
            except (OSError, ValueError):
                return

    def _read_loop(self, conn: multiprocessing.connection.Connection, proc: Any) -> None:
        try:
            while True:
                msg = conn.recv()
                if msg[0] == "ready":
                    self.ready.set()
                    continue
                with self.lock:
                    loop, fut = self.pending.pop(msg[0], (None, None)) if self.proc is proc else (None, None)
                if loop is not None and fut is not None:
                    loop.call_soon_threadsafe(_settle, fut, msg)
        except (EOFError, OSError):
            pass
        with self.lock:
            if self.proc is not proc:  # already replaced (and its requests failed) by _start
                return
            self.alive = False
            gone, self.pending = self.pending, {}
        self.ready.set()
        _fail(gone)

    async def call(self, op: str, *args: Any) -> Any:
        """Send ``op(*args)`` to the worker and await its result (ShardError when it failed)."""
        if not self.alive or not self.proc.is_alive():
            log.warning("worker process %d is gone (exit code %s): starting a new one", self.index, self.proc.exitcode)
            self.close()
            self._start()  # from the event loop's (main) thread: the worker's parent-death signal follows it
        loop = asyncio.get_running_loop()
        fut: asyncio.Future[Any] = loop.create_future()
        rid = next(self._ids)
        with self.lock:
            self.pending[rid] = (loop, fut)
        self.outbox.put((rid, op, args))
        return await fut

    def tell(self, op: str, *args: Any) -> None:
        """Send ``op(*args)`` without waiting for its answer."""
        if self.alive:
            self.outbox.put((next(self._ids), op, args))

    def close(self, timeout_s: float = 5.0) -> None:
        """Ask the worker to stop, wait up to ``timeout_s`` for it, then terminate it."""
        self.outbox.put((next(self._ids), "stop", ()))
        self.outbox.put(None)
        self.proc.join(timeout_s)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout_s)
        self.conn.close()


def _fail(pending: dict[int, tuple[asyncio.AbstractEventLoop, asyncio.Future[Any]]]) -> None:
    """Answer requests whose worker process stopped with ShardError("stopped")."""
    for loop, fut in pending.values():
        loop.call_soon_threadsafe(_settle, fut, (None, "error", "stopped", "the worker process stopped"))


def _settle(fut: asyncio.Future[Any], msg: tuple[Any, ...]) -> None:
    if fut.done():
        return
    if msg[1] == "ok":
        fut.set_result(msg[2])
    else:
        fut.set_exception(ShardError(msg[2], msg[3]))


class Shards:
    """``n`` worker processes; a session's requests go to ``shard_of(id, n)``."""

    def __init__(self, n: int, maps: dict[str, Path], data_dir: Path) -> None:
        self.shards = [Shard(i, maps, data_dir) for i in range(n)]

    def of(self, sid: str) -> Shard:
        """The shard that owns session ``sid``."""
        return self.shards[shard_of(sid, len(self.shards))]

    async def match(self, map_name: str, walk_body: bytes | None, sid: str | None) -> dict[str, Any]:
        """:meth:`ShardState.match` on the match thread of the worker with the fewest matches in hand (the
        lowest index among equals); ShardError as :meth:`Shard.call`."""
        shard = min(self.shards, key=lambda s: s.matching)
        shard.matching += 1
        try:
            out: dict[str, Any] = await shard.call("match", map_name, walk_body, sid)
            return out
        finally:
            shard.matching -= 1

    def wait_ready(self, timeout_s: float = 600.0) -> None:
        """Block until every worker has loaded its maps and warmed up (NavpdrError if one stopped)."""
        for s in self.shards:
            s.ready.wait(timeout_s)
            if not s.alive:
                raise NavpdrError(f"navpdr serve: worker process {s.index} stopped while starting (see its log above)")

    def close(self) -> None:
        """Stop every worker."""
        for s in self.shards:
            s.close()

"""Bulk matching on dask.distributed: many walks onto one map, each walk's ``navpdr match --json`` in a file.

:func:`run_batch` sends every walk to a Dask cluster (a :class:`distributed.LocalCluster` on this machine by
default, or an existing scheduler), one task per walk. A task reads the walk, runs the PDR and the matcher
exactly as ``navpdr match WALK --map MAP --json --seed S`` does (:func:`match_json`) and returns the JSON
text; the client writes it atomically to ``OUT/<walk>.json`` and keeps two tables, ``OUT/summary.csv`` (one
row per matched walk, :data:`SUMMARY_COLUMNS`) and ``OUT/failures.csv`` (the walk and its one-line error,
:data:`FAILURE_COLUMNS`). A walk that fails is a row of failures.csv; the others go on.

Each worker process loads the map once (:func:`worker_network`, a cache keyed by the map file) and keeps it
for every later task. Workers read the walk and map files by path: on a cluster of several machines those
paths must be the same on every machine (a shared file system), and navpdr must be installed there.
"""

from __future__ import annotations

import contextlib
import csv
import importlib
import io
import json
import os
import threading
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from navpdr._io import atomic_write, require_file
from navpdr.errors import ConfigError, InputError, MapError, NavpdrError, collect_warnings

if TYPE_CHECKING:
    from navpdr.matching.network import MatchNetwork

#: Columns of ``summary.csv``: the walk's name (its file name without ``.csv``), its matched steps, the
#: distinct streets of its path, its turn decisions, the JSON's ``confidence`` and ``warnings`` when it has
#: them (empty otherwise), and the seconds its task took (read, PDR, match; not the worker's one map load).
SUMMARY_COLUMNS: tuple[str, ...] = ("walk", "steps", "streets", "decisions", "confidence", "warnings", "seconds")
#: Columns of ``failures.csv``: the walk's name and its error on one line.
FAILURE_COLUMNS: tuple[str, ...] = ("walk", "error")
#: Seconds between two rewrites of summary.csv and failures.csv while a batch runs (they are rewritten at
#: the end, and when the batch is interrupted, too).
TABLES_EVERY_S = 5.0


def find_walks(inputs: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str] | None = None) -> list[Path]:
    """The walk files of ``inputs``: each a walk CSV, or a folder whose ``*.csv`` files are taken (sorted;
    the batch's own summary.csv and failures.csv excluded when the folder is the output folder ``out``).

    Raises :class:`InputError` when an input does not exist, when there are no walks, or when two walks
    have the same name (the output file ``<name>.json`` would be the same)."""
    tables = {(Path(out) / n).resolve() for n in ("summary.csv", "failures.csv")} if out is not None else set()
    walks: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            walks.extend(sorted(q for q in p.glob("*.csv") if q.is_file() and q.resolve() not in tables))
        elif p.exists():
            walks.append(p)
        else:
            raise InputError(f"walk not found: {p}")
    if not walks:
        raise InputError(f"no walks to match: no .csv file in {', '.join(str(Path(i)) for i in inputs) or '(none)'}")
    seen: dict[str, Path] = {}
    for w in walks:
        if w.stem in seen:
            raise InputError(f"two walks named {w.stem!r} ({seen[w.stem]} and {w}): their outputs would collide")
        seen[w.stem] = w
    return walks


def prepare_out(out: str | os.PathLike[str]) -> Path:
    """Create the output folder ``out`` if needed; :class:`InputError` when it cannot be created or written."""
    d = Path(out)
    try:
        d.mkdir(parents=True, exist_ok=True)
        with atomic_write(d / ".navpdr-write-test"):
            pass
        (d / ".navpdr-write-test").unlink()
    except (OSError, InputError) as exc:
        raise InputError(f"cannot write to --out {d}: {exc.strerror if isinstance(exc, OSError) else exc}") from None
    return d


_NETWORKS: dict[tuple[str, int, int], Any] = {}
_NETWORKS_LOCK = threading.Lock()
_MAP_LOADS = 0


def worker_network(map_path: str) -> Any:
    """The :class:`navpdr.network.walknetwork.WalkNetwork` of ``map_path``, loaded once per process (a cache
    keyed by the resolved path, modification time and size, so a rebuilt map is loaded again)."""
    global _MAP_LOADS
    from navpdr.network.walknetwork import WalkNetwork

    p = Path(map_path).resolve()
    st = p.stat()
    key = (str(p), st.st_mtime_ns, st.st_size)
    with _NETWORKS_LOCK:
        if key not in _NETWORKS:
            _NETWORKS.clear()  # one map per batch: do not keep an old one alive beside it
            _NETWORKS[key] = WalkNetwork.load(p)
            _MAP_LOADS += 1
        return _NETWORKS[key]


def map_loads() -> int:
    """How many times this process loaded a map through :func:`worker_network`."""
    return _MAP_LOADS


def match_json(walk_path: str | os.PathLike[str], network: MatchNetwork, seed: int = 0, config: str = "") -> str:
    """The text ``navpdr match WALK --map MAP --json --seed SEED --config CONFIG`` prints for ``walk_path`` on
    ``network``: the default PDR (:func:`navpdr.matching.match.matching_pdr_config`) and
    ``MatchConfig(seed=seed).overridden(config)``."""
    from navpdr.cli._common import json_text, warning_list
    from navpdr.matching import MatchConfig, match_walk
    from navpdr.matching.match import matching_pdr_config
    from navpdr.walk import read_walk

    with collect_warnings() as found:  # the input's warnings, as navpdr match collects them
        cfg = MatchConfig(seed=seed).overridden(config)
        res, _track = match_walk(read_walk(walk_path), network, cfg, matching_pdr_config())
    doc = res.to_json()
    if found:
        doc = {**doc, "warnings": warning_list(found, doc.get("warnings"))}
    return json_text(doc)


def one_line(exc: BaseException) -> str:
    """An error on one line: a :class:`NavpdrError`'s message, else the exception's type and message."""
    text = str(exc) if isinstance(exc, NavpdrError) else f"{type(exc).__name__}: {exc}"
    return " ".join(text.split()) or type(exc).__name__


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, list | tuple):
        return "; ".join(_cell(v) for v in value)
    if isinstance(value, dict):
        return json.dumps(value, ensure_ascii=False, sort_keys=True, separators=(",", ":"))
    return str(value)


def summary_row(walk: str, match: dict[str, Any], seconds: float | None) -> dict[str, str]:
    """The summary.csv row of ``walk`` from its parsed match JSON (``seconds`` None: unknown, empty)."""
    streets = {seg.get("street") for seg in match.get("path", []) if seg.get("street")}
    return {
        "walk": walk,
        "steps": str(len(match.get("positions", []))),
        "streets": str(len(streets)),
        "decisions": str(len(match.get("decisions", []))),
        "confidence": _cell(match.get("confidence")),
        "warnings": _cell(match.get("warnings")),
        "seconds": "" if seconds is None else f"{seconds:.3f}",
    }


@dataclass(frozen=True)
class WalkOutcome:
    """What one task returns: the walk's name, its JSON text and summary row, or its one-line error."""

    walk: str
    text: str | None
    row: dict[str, str] | None
    error: str | None
    seconds: float


def match_task(walk_path: str, map_path: str, seed: int, config: str = "") -> WalkOutcome:
    """One walk on a worker: :func:`match_json` on the worker's cached map; never raises for a bad walk."""
    name = Path(walk_path).stem
    t0 = time.perf_counter()
    try:
        try:
            net = worker_network(map_path)
        except (OSError, NavpdrError) as exc:
            raise MapError(f"map {map_path}: {one_line(exc)}") from None
        t0 = time.perf_counter()
        text = match_json(walk_path, net, seed, config)
        seconds = time.perf_counter() - t0
        return WalkOutcome(name, text, summary_row(name, json.loads(text), seconds), None, seconds)
    except Exception as exc:  # a bad walk is a failures.csv row, never the end of the batch
        return WalkOutcome(name, None, None, one_line(exc), time.perf_counter() - t0)


@dataclass
class BatchReport:
    """How a batch went: walks ``matched`` now, ``skipped`` (done before, ``--resume``), ``failed``; the
    dashboard address (None when the scheduler serves none) and the output folder."""

    out: Path
    matched: int = 0
    skipped: int = 0
    failed: int = 0
    dashboard: str | None = None
    failures: dict[str, str] = field(default_factory=dict)


def _read_table(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def _write_table(path: Path, columns: Sequence[str], rows: list[dict[str, str]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    with atomic_write(path) as fh:
        fh.write(buf.getvalue())


def _distributed() -> Any:
    """``dask.distributed``, untyped (it ships no type information mypy can check calls against)."""
    return importlib.import_module("distributed")


def _done_rows(walks: Sequence[Path], out: Path) -> dict[str, dict[str, str]]:
    """The summary rows of the walks whose ``out/<walk>.json`` is there (``--resume``), rebuilt from their
    JSON, the seconds taken from the earlier summary.csv (empty when it has none)."""
    try:
        seconds = {r.get("walk", ""): r.get("seconds") or "" for r in _read_table(out / "summary.csv")}
    except (OSError, csv.Error, UnicodeDecodeError):
        seconds = {}
    rows: dict[str, dict[str, str]] = {}
    for w in walks:
        done = out / f"{w.stem}.json"
        if done.exists():
            try:
                rows[w.stem] = summary_row(w.stem, json.loads(done.read_text(encoding="utf-8")), None)
            except (OSError, ValueError, AttributeError):
                continue  # not a match JSON after all: the walk is matched again
            rows[w.stem]["seconds"] = seconds.get(w.stem, "")
    return rows


@contextlib.contextmanager
def open_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A Dask client: on the scheduler at ``scheduler`` (e.g. ``tcp://10.0.0.5:8786``), else on a new
    :class:`distributed.LocalCluster` of ``workers`` single-threaded processes (default: the CPUs this
    process may use), closed on exit. :class:`NavpdrError` when the scheduler cannot be reached."""
    import logging

    dd = _distributed()
    if scheduler is not None:
        if workers is not None:
            raise ConfigError("--workers sizes the local cluster; with --scheduler the cluster has its own workers")
        try:
            client = dd.Client(scheduler, timeout="20s")
        except (OSError, ValueError, TypeError) as exc:
            raise NavpdrError(f"cannot reach the Dask scheduler at {scheduler}: {one_line(exc)}") from None
        try:
            yield client
        finally:
            client.close()
        return
    n = workers if workers is not None else len(os.sched_getaffinity(0))
    if n < 1:
        raise ConfigError(f"--workers must be 1 or more, got {n}")
    with contextlib.ExitStack() as stack:
        stack.enter_context(_dask_config().set(LOCAL_WORKER_CONFIG))
        try:
            with warnings.catch_warnings():  # the dashboard's port taken: the address printed says where it is
                warnings.filterwarnings("ignore", message="Port .* is already in use")
                cluster = stack.enter_context(
                    dd.LocalCluster(n_workers=n, threads_per_worker=1, processes=True, silence_logs=logging.ERROR)
                )
            client = stack.enter_context(dd.Client(cluster))
        except (OSError, RuntimeError, TimeoutError) as exc:
            raise NavpdrError(f"cannot start a local Dask cluster of {n} workers: {one_line(exc)}") from None
        yield client


#: Dask settings of the local cluster's workers. Dask starts worker processes with
#: ``MALLOC_TRIM_THRESHOLD_=65536``, which also turns off glibc's adaptive mmap threshold: every numpy array
#: over 128 KiB the matcher makes is then fresh mmapped memory, page-faulted on first touch (what that costs:
#: docs/batch.md). Unset, the workers match as fast as a plain process.
LOCAL_WORKER_CONFIG: dict[str, Any] = {"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}


def _dask_config() -> Any:
    """``dask.config`` (untyped)."""
    return importlib.import_module("dask.config")


def dashboard_link(client: Any) -> str | None:
    """The Dask dashboard's address, None when the scheduler serves no dashboard (bokeh not installed)."""
    services = client.scheduler_info().get("services", {})
    return str(client.dashboard_link) if "dashboard" in services else None


def run_batch(
    walks: Sequence[Path],
    map_path: str | os.PathLike[str],
    out: Path,
    client: Any,
    seed: int = 0,
    resume: bool = False,
    on_start: Callable[[int, int], None] | None = None,
    on_outcome: Callable[[WalkOutcome], None] | None = None,
    config: str = "",
) -> BatchReport:
    """Match ``walks`` on ``map_path`` on ``client``'s cluster, writing ``out/<walk>.json``, summary.csv and
    failures.csv (rows in the order of ``walks``).

    ``resume``: walks whose ``<walk>.json`` exists are skipped (their summary row is rebuilt from it, seconds
    from the earlier summary.csv); failed walks are tried again. ``on_start(to_match, skipped)`` is called
    once before the first task, ``on_outcome`` after each walk. The tables are rewritten every
    :data:`TABLES_EVERY_S` seconds and when the batch ends or is interrupted, so an interrupted batch resumed
    with ``resume=True`` leaves the same files as one run to the end. ``config``: MatchConfig overrides
    (``"key=value,…"``, as ``navpdr match --config``), checked before the first task."""
    from navpdr.matching.config import MatchConfig

    map_str = str(require_file(map_path, "map file", MapError).resolve())
    MatchConfig(seed=seed).overridden(config)  # a bad override is one ConfigError here, not a failure per walk
    order = [w.stem for w in walks]
    rows = _done_rows(walks, out) if resume else {}
    failures: dict[str, str] = {}
    todo = [w for w in walks if w.stem not in rows]
    report = BatchReport(out=out, skipped=len(walks) - len(todo), dashboard=dashboard_link(client))

    def write_tables() -> None:
        _write_table(out / "summary.csv", SUMMARY_COLUMNS, [rows[n] for n in order if n in rows])
        failed = [{"walk": n, "error": failures[n]} for n in order if n in failures]
        _write_table(out / "failures.csv", FAILURE_COLUMNS, failed)

    if on_start is not None:
        on_start(len(todo), report.skipped)
    threads = sum(w.get("nthreads", 1) for w in client.scheduler_info().get("workers", {}).values())
    window = max(2, 2 * threads)  # tasks in flight: every thread busy, results fetched as they come
    pending = iter(todo)
    by_future: dict[Any, Path] = {}
    for w in [w for _, w in zip(range(window), pending, strict=False)]:
        by_future[client.submit(match_task, str(w), map_str, seed, config, pure=False)] = w
    queue = _distributed().as_completed(list(by_future))
    last_tables = time.monotonic()
    try:
        for fut in queue:
            w = by_future.pop(fut)
            try:
                outcome: WalkOutcome = fut.result()
            except Exception as exc:  # the task itself died (a worker lost, killed): that walk failed
                outcome = WalkOutcome(w.stem, None, None, one_line(exc), 0.0)
            fut.release()
            if outcome.text is not None and outcome.row is not None:
                with atomic_write(out / f"{outcome.walk}.json") as fh:
                    fh.write(outcome.text)
                rows[outcome.walk] = outcome.row
                failures.pop(outcome.walk, None)
                report.matched += 1
            else:
                (out / f"{outcome.walk}.json").unlink(missing_ok=True)  # no stale answer beside a failure
                rows.pop(outcome.walk, None)
                failures[outcome.walk] = outcome.error or "failed"
                report.failed += 1
            nxt = next(pending, None)
            if nxt is not None:
                f2 = client.submit(match_task, str(nxt), map_str, seed, config, pure=False)
                by_future[f2] = nxt
                queue.add(f2)
            if on_outcome is not None:
                on_outcome(outcome)
            if time.monotonic() - last_tables >= TABLES_EVERY_S:
                write_tables()
                last_tables = time.monotonic()
    finally:
        for fut in by_future:
            fut.cancel()
        write_tables()
    report.failures = {n: failures[n] for n in order if n in failures}
    return report

"""Fill numba's cache with every compiled matcher kernel, so that no ``navpdr match`` pays the compiling.

The kernels (:mod:`navpdr.matching._kernels`, :mod:`navpdr.matching._align_kernel`,
:mod:`navpdr.matching.history`, :mod:`navpdr.matching._hmm_kernel`) are ``numba.njit(cache=True)``: compiled
on their first call and written to
numba's cache, from which every later process loads them. :func:`warm_up` makes those first calls — a short
synthetic walk round a small grid of streets, matched offline (full and pruned histories) and online — so
that the compiling (about 30 s of CPU on a loaded 2-core machine) happens once, at install (``navpdr
warmup``, which the README's install command and ``.ci/run`` run), instead of in a user's first match.

Where the cache lives is numba's choice: ``NUMBA_CACHE_DIR`` when set, else ``__pycache__`` beside the
kernels' source when that folder is writable, else the user's cache folder (``~/.cache/numba``), else (a
read-only install) a temporary folder (:mod:`navpdr.matching._numba_cache`). An entry is keyed by the source
file's path, modification time and size, so changing a kernel's module recompiles it once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from types import ModuleType

import networkx as nx
import numpy as np
from numba.core.registry import CPUDispatcher

from navpdr.geo import LocalFrame
from navpdr.track import Track

#: Grid of the synthetic walk: nodes per side and their spacing (metres).
GRID_NODES = 4
GRID_SPACING_M = 40.0
#: The synthetic walk's step length (metres) and period (seconds).
STEP_M = 0.7
STEP_S = 0.55


@dataclass(frozen=True)
class WarmupReport:
    """What :func:`warm_up` did: ``kernels`` compiled dispatchers found, ``signatures`` their compiled
    signatures in all, ``seconds`` wall clock, ``cache_dirs`` where numba keeps them."""

    kernels: int
    signatures: int
    seconds: float
    cache_dirs: tuple[str, ...]


def kernel_modules() -> tuple[ModuleType, ...]:
    """The modules whose numba kernels the matcher calls."""
    from navpdr.matching import _align_kernel, _hmm_kernel, _kernels, history

    return (_kernels, _align_kernel, history, _hmm_kernel)


def dispatchers() -> dict[str, CPUDispatcher]:
    """Every numba dispatcher of :func:`kernel_modules`, by ``module.name``."""
    out: dict[str, CPUDispatcher] = {}
    for mod in kernel_modules():
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                out[f"{mod.__name__}.{name}"] = obj
    return out


def _grid(frame: LocalFrame) -> nx.MultiDiGraph:
    """A ``GRID_NODES`` × ``GRID_NODES`` grid of two-way streets, osmnx-style (WGS-84 node x/y)."""
    g = nx.MultiDiGraph()
    g.graph["crs"] = "epsg:4326"
    for i in range(GRID_NODES):
        for j in range(GRID_NODES):
            lat, lon = frame.to_latlon(i * GRID_SPACING_M, j * GRID_SPACING_M)
            g.add_node(10 * i + j, y=float(lat), x=float(lon))
    for i in range(GRID_NODES):
        for j in range(GRID_NODES):
            for a, b in ((10 * i + j, 10 * (i + 1) + j), (10 * i + j, 10 * i + j + 1)):
                if b in g.nodes:
                    g.add_edge(a, b, highway="footway", osmid=100 * a + b)
                    g.add_edge(b, a, highway="footway", osmid=100 * a + b)
    return g


def _track(frame: LocalFrame) -> Track:
    """Steps round the grid's boundary and once across it (seven turns), headings exact, no GNSS."""
    side = (GRID_NODES - 1) * GRID_SPACING_M
    corners = np.array([[0, 0], [side, 0], [side, side], [0, side], [0, GRID_SPACING_M], [side, GRID_SPACING_M]])
    legs = np.diff(corners, axis=0)
    heading, length = [], []
    for dx, dy in legs.tolist():
        n = round(float(np.hypot(dx, dy)) / STEP_M)
        heading += [float(np.degrees(np.arctan2(dx, dy)) % 360.0)] * n
        length += [float(np.hypot(dx, dy) / n)] * n
    t = (np.arange(len(length)) + 1) * STEP_S
    return Track.from_steps(t, np.array(length), np.array(heading), frame, t0_s=0.0, start_acc_m=3.0)


def warm_up(n_particles: int = 64) -> WarmupReport:
    """Call every matcher kernel once with the argument types a match uses (compiling it, or loading it from
    numba's cache); ``n_particles`` only sets how long that takes (the types do not depend on it)."""
    from navpdr.matching.config import MatchConfig
    from navpdr.matching.match import extract, match_track, run_filter
    from navpdr.matching.online import match_track_online
    from navpdr.network.walknetwork import WalkNetwork

    t0 = time.perf_counter()
    frame = LocalFrame(35.0, 135.9)
    net = WalkNetwork.from_graph(_grid(frame))
    track = _track(frame)
    cfg = MatchConfig().updated(n_particles=n_particles, min_runs=1, max_runs=1)
    match_track(track, net, config=cfg)  # the pruned history: compaction, support, checkpoints, alignment
    match_track(track, net, config=cfg.updated(scale_estimate="mean"))  # the smoother's sweep to one row
    match_track(track, net, config=cfg.updated(method="hmm"))  # the opt-in HMM matcher's Viterbi
    hist, g = run_filter(track, net, config=cfg)  # the full history's ancestry kernels
    extract(track, net, hist, g, cfg)
    hist.release()
    match_track_online(track, net, config=cfg, runs=1)
    kernels = dispatchers()
    caches = [getattr(d, "_cache", None) for d in kernels.values()]
    dirs = {str(c._cache_path) for c in caches if c is not None and hasattr(c, "_cache_path")}
    return WarmupReport(
        kernels=len(kernels),
        signatures=sum(len(d.signatures) for d in kernels.values()),
        seconds=time.perf_counter() - t0,
        cache_dirs=tuple(sorted(dirs)),
    )

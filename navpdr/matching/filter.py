"""The graph-constrained particle filter: one compiled update per PDR step.

Why a particle filter (and not an HMM over edges, as GNSS matchers use): a dead-reckoned track is not a
noisy absolute position but a chain of relative steps whose errors are *systematic* — a heading bias that
drifts, a step-length scale error — plus an uncertain start. Those are continuous hidden states coupled to
the position on the graph; a particle carries all of them jointly and the graph itself (where the
intersections are and which ways they lead) is what estimates them: only particles whose bias and scale
put them at an intersection exactly when the PDR heading turns survive.

Particle state (arrays of length P):

* ``edge`` undirected edge index, ``off_m`` offset from its u end (metres), ``dir`` +1 walking u -> v,
  −1 walking v -> u;
* ``bias_deg`` heading bias b = PDR heading − true heading (degrees), a slow random walk;
* ``scale`` step-length scale s = true length / PDR length, a slow random walk.

Update for step k with PDR length L_k and heading ψ_k (degrees from north):

1. resample (systematic) if the effective sample size of the previous weights is below the threshold, and
   roughen the copies (small noise on scale, bias and offset);
2. drift b and s; move s·L_k·(1 + noise) along the edge; past an edge end, choose the next edge among the
   node's incident edges with probability ∝ prior · (floor + von Mises agreement of the exit bearing with
   the corrected look-ahead heading ψ̄_k − b), the prior of turning back being small (but 1 at a dead end);
   repeat for short edges; rarely turn back mid-edge; with ``MatchConfig.corners.corner_radius_m`` > 0 the walker
   rounds the bend of each node crossed and so moves on the cut of that corner further
   (:func:`navpdr.matching._kernels.corner_cut_m`). Optionally the turn backs are drawn from a proposal
   instead of these priors (``MatchConfig.motion.uturn_mid_proposal``, ``uturn_proposal``): mid-edge with a
   per-step probability that rises towards ``uturn_mid_proposal`` as the corrected look-ahead heading points
   back along the edge, at a node with the turn-back prior ``uturn_proposal`` in the exit rule; the weight is
   multiplied by prior / proposal of the move drawn (importance sampling), so the model — the posterior in
   expectation — is the same and only which hypotheses get particles changes. Optionally a turn back is a
   turn in progress (``MatchConfig.motion.turn_round_steps`` > 0; 0 = off, a turn back at a point in no
   time): the turn back chosen at a node (always at a dead end; its exit agreement then that of the nearest
   bearing turned ≥ 90° off the arrival one) or drawn mid-edge (the prior, plus ``turn_round_mid_prob`` × the
   same agreement of the look-ahead) puts the particle in a *turning round* state (steps spent, side of the
   sweep): it advances ``turn_round_advance`` of each step (0: on the spot), and it leaves the state reversed
   when the corrected heading is within ``turn_round_tol_deg`` of the reverse bearing, or as it arrived
   after ``turn_round_steps`` steps (reversed at a dead end); with the settling end
   (``turn_round_settle_steps`` > 0) it leaves only once the heading has turned 45° and then held (turned
   less than ``turn_round_settle_rate_deg`` a step) for that many steps, by the way the held heading is within
   the tolerance of — at a node any of its ways, a side way too — not as soon as it touches the reverse one
   (``turn_round_settle_stride`` 1: that rate over a stride, two steps, so the heading's sway from one foot to
   the other is no turning; ``turn_round_quick_steps`` Q > 0: a heading at the reverse bearing within the
   turn's first Q steps ends it at once, a quick turn back; ``turn_round_settle_give_up`` 1: a heading
   settled on no way ends the turn as the particle arrived);
3. weight by floor + (1 − floor)·exp(κ(cos Δ − 1)), Δ = (ψ_k − b) − bearing of the particle's travel
   direction (while turning round, Δ from the nearest bearing of the sweep from the arrival bearing round to
   the reverse one on its side, times the density of a heading spread over that half circle relative to
   this likelihood's peak, σ√(2/π); half that before the side is known:
   :func:`navpdr.matching._kernels.sweep_agree`), and, with a good GNSS fix z, by floor + exp(−|ν|²/2S),
   ν = z − position − b_gnss the
   innovation against the particle's estimate b_gnss of the slow GNSS error (a Kalman mean per particle,
   Rao-Blackwellised: the variance P and so S = P + σ_white² and the gain P/S are common to all particles;
   ``MatchConfig.gnss.gnss_bias_share`` = 0 gives the independent-fix weight floor + exp(−d²/2σ²)).
4. where the walker stood still after the step (the next step came more than ``pause_min_s`` later), by
   the pause likelihood (floor + exp(−x²/2σ²)) / (1 + floor), x the particle's distance from the point
   ``pause_before_m`` before the intersection (node of degree ≥ 3) at either end of its edge: pedestrians
   mostly stop at crossings, so a pause tells where along a street the walker is, as a turn does; the
   floor is the odds (``pause_node_share``) of a pause anywhere else (see
   :func:`navpdr.matching.pauses.pause_floor`).

Each step's states, weights, the node last crossed and the resampling parents are kept, so the caller can
back-track the lineage of the best final particle — a smoothed, graph-consistent path.

The update itself is a numba kernel (:mod:`navpdr.matching._kernels`): one loop over the particles per step,
since a per-particle model with node crossings does not vectorise into a few array operations.

With ``MatchConfig.particles.adapt_min`` > 0 only that many particles are stepped while the walk is simple
(:func:`navpdr.matching._kernels.target_count`); the other columns weigh 0 (docs/matcher.md, "Adaptive
particle count").
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr.errors import MatchError
from navpdr.matching import _kernels as _k
from navpdr.matching.config import MatchConfig
from navpdr.matching.gnss_along import ISOTROPIC, AlongTrackGnss
from navpdr.matching.graph import MatchGraph

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


#: Largest total size (bytes) of released history arrays a thread keeps for reuse.
POOL_MAX_BYTES = 256 * 2**20
#: The per-particle arrays of a :class:`History` and their dtypes.
_FIELDS: tuple[tuple[str, type], ...] = (
    ("edge", np.int32),
    ("off_m", np.float32),
    ("dir", np.int8),
    ("via", np.int32),
    ("bias_deg", np.float32),
    ("scale", np.float32),
    ("dist_m", np.float32),
    ("weight", np.float32),
    ("parent", np.int32),
)
_LOCAL = threading.local()


def _pool() -> list[dict[str, npt.NDArray[Any]]]:
    """This thread's released histories: per history its flat buffers by field name, oldest first."""
    pool: list[dict[str, npt.NDArray[Any]]] | None = getattr(_LOCAL, "pool", None)
    if pool is None:
        pool = []
        _LOCAL.pool = pool
    return pool


def clear_history_pool() -> None:
    """Free the history arrays this thread keeps for reuse."""
    _pool().clear()


def _nbytes(buffers: dict[str, npt.NDArray[Any]]) -> int:
    return sum(b.nbytes for b in buffers.values())


def _buffers(shape: tuple[int, int], pooled: bool) -> dict[str, npt.NDArray[Any]]:
    """(rows, P) arrays of every history field: views of the smallest large-enough released history when
    ``pooled`` (stale contents), else new zeros (``via`` −1). When no released history is large enough the
    pool is emptied first, so the smaller ones are not kept alive beside the new arrays."""
    need = shape[0] * shape[1]
    pool = _pool()
    if pooled:
        fits = [i for i, bufs in enumerate(pool) if bufs["edge"].size >= need]
        if fits:
            bufs = pool.pop(min(fits, key=lambda i: pool[i]["edge"].size))
            return {name: b[:need].reshape(shape) for name, b in bufs.items()}
        pool.clear()
    # a pooled buffer gets room for a walk half as long again (untouched pages cost no memory)
    cap = need + need // 2 if pooled else need
    out: dict[str, npt.NDArray[Any]] = {}
    for name, dtype in _FIELDS:
        buf: npt.NDArray[Any] = np.zeros(cap, dtype)
        if name == "via":
            buf[:need] = -1
        out[name] = buf[:need].reshape(shape)
    return out


@dataclass(eq=False)
class History:
    """Per-step record of the filter (row 0 = the initial state, row k = after step k), P particles."""

    edge: npt.NDArray[np.int32]
    off_m: npt.NDArray[np.float32]
    dir: npt.NDArray[np.int8]
    via: npt.NDArray[np.int32]  # node index last crossed during the step, -1 if none
    bias_deg: npt.NDArray[np.float32]
    scale: npt.NDArray[np.float32]  # effective step scale of the step: s × (1 + γ (cadence − reference))
    dist_m: npt.NDArray[np.float32]  # distance each particle has walked since the start, metres (0.5 mm at 5 km)
    weight: npt.NDArray[np.float32]  # normalised weights after the step's update
    parent: npt.NDArray[np.int32]  # index at row k-1 of each particle's ancestor
    loglik: FloatArray  # (K+1,) log mean likelihood of each step (how well the best hypotheses explain it)

    @classmethod
    def empty(cls, n_rows: int, n_particles: int, pooled: bool = False) -> History:
        """Allocate a history for ``n_rows`` rows of ``n_particles`` particles.

        ``pooled``: take the arrays from this thread's pool of released histories when it holds large enough
        ones (see :meth:`release`); their contents are then stale, so every row must be recorded before it is
        read (as :func:`navpdr.matching.match.run_filter` does). Reusing memory that is already mapped saves
        the page faults of first touching it (docs/matcher.md has the figures)."""
        return cls(**_buffers((n_rows, n_particles), pooled), loglik=np.zeros(n_rows))

    def release(self) -> None:
        """Give the arrays to this thread's pool for the next pooled :meth:`empty` (keeps at most
        :data:`POOL_MAX_BYTES`); the history must not be used afterwards."""
        owners = {}
        for name, _dtype in _FIELDS:
            a = getattr(self, name)
            owners[name] = a.base if isinstance(a.base, np.ndarray) and a.base.ndim == 1 else a.reshape(-1)
        if _nbytes(owners) > POOL_MAX_BYTES:
            return  # too large to keep: freed with the history
        pool = _pool()
        pool.append(owners)
        while sum(_nbytes(bufs) for bufs in pool) > POOL_MAX_BYTES:
            pool.pop(0)  # the oldest first

    def lineage(self, final: int, upto: int | None = None) -> IntArray:
        """Particle index at each row 0..upto (default: last row) of the ancestry of particle ``final``."""
        last = self.edge.shape[0] - 1 if upto is None else upto
        idx = np.zeros(last + 1, dtype=np.int64)
        i = int(final)
        for k in range(last, -1, -1):
            idx[k] = i
            i = int(self.parent[k, i])
        return idx

    def ancestors(self, particles: IntArray, row_from: int, row_to: int) -> IntArray:
        """Indices at ``row_to`` (<= row_from) of the ancestors of ``particles`` taken at ``row_from``."""
        p = np.asarray(particles, dtype=np.int64)
        parent = self.parent
        for k in range(row_from, row_to, -1):
            p = parent[k].take(p)
        return p.astype(np.int64)


class CadenceTracker:
    """Causal cadence of the steps pushed so far, as a deviation from a reference (Hz).

    The cadence is the inverse of the mean of the last ``window`` step periods (seconds between
    consecutive step times) that look like walking (0.25–1.2 s; a pause or a missed step is skipped). It
    depends only on past steps, so the offline and online matchers see the same values.
    """

    MIN_PERIOD_S = 0.25
    MAX_PERIOD_S = 1.2

    def __init__(self, ref_hz: float, window: int) -> None:
        self.ref_hz = float(ref_hz)
        self.periods: deque[float] = deque(maxlen=max(int(window), 1))
        self.last_t: float | None = None

    def push(self, t_s: float | None) -> float:
        """Take the next step's time; return its cadence minus ``ref_hz`` (0 until a period is known)."""
        if t_s is None or not math.isfinite(t_s):
            return 0.0
        if self.last_t is not None:
            period = float(t_s) - self.last_t
            if self.MIN_PERIOD_S <= period <= self.MAX_PERIOD_S:
                self.periods.append(period)
        self.last_t = float(t_s)
        if not self.periods:
            return 0.0
        return len(self.periods) / sum(self.periods) - self.ref_hz


def cadence_deviation_hz(t_s: npt.ArrayLike, ref_hz: float, window: int) -> FloatArray:
    """What :class:`CadenceTracker` returns for each of the step times ``t_s`` (seconds, increasing), at once:
    per step the inverse mean of the last ``window`` walking periods so far minus ``ref_hz`` (Hz; 0 until one
    is known)."""
    t = np.asarray(t_s, dtype=np.float64)
    p = np.diff(t)
    ok = (p >= CadenceTracker.MIN_PERIOD_S) & (p <= CadenceTracker.MAX_PERIOD_S)
    csum = np.concatenate([[0.0], np.cumsum(p[ok])])
    count = np.concatenate([[0], np.cumsum(ok)])  # walking periods known at each step
    n = np.minimum(count, max(int(window), 1))
    span = csum[count] - csum[count - n]
    out: FloatArray = np.where(n > 0, n / np.where(span > 0, span, 1.0) - ref_hz, 0.0)
    return out


class ParticleFilter:
    """Particle filter on a :class:`MatchGraph`; call :meth:`step` once per PDR step.

    The update runs in a compiled kernel (:func:`navpdr.matching._kernels.step`, one loop over particles)
    with the filter's own random generator (seeded from ``config.seed``): two filters with the same seed
    and inputs give bit-identical histories, whatever other filters run beside them.
    """

    def __init__(
        self,
        graph: MatchGraph,
        config: MatchConfig,
        start_xy: FloatArray,
        start_sigma_m: float,
        scale_centre: float = 1.0,
    ) -> None:
        self.g = graph
        self.cfg = config
        self.rng = np.random.default_rng(config.seed)
        n = config.particles.n_particles
        sigma = max(float(start_sigma_m), 1.0) if math.isfinite(start_sigma_m) else config.particles.start_sigma_m
        radius = max(config.particles.init_radius_min_m, 3.0 * sigma)
        e, off, dist = graph.sample_near(np.asarray(start_xy, dtype=np.float64), radius)
        if e.size == 0:
            raise MatchError(
                f"no walkable way of the map within {radius:.0f} m of the walk's start; "
                "check the map covers the walk (or give the start a larger accuracy)"
            )
        prior = np.exp(-0.5 * (dist / sigma) ** 2) + 1e-12
        pick = self._systematic(prior / prior.sum(), n)
        edge = e[pick].astype(np.int64)
        jitter = self.rng.uniform(-0.5, 0.5, n)
        self.scale_lo = config.motion.scale_min * scale_centre
        self.scale_hi = config.motion.scale_max * scale_centre
        #: float state rows (offset m, bias deg, scale, distance walked m, normalised weight, gait slope
        #: per Hz, effective scale of the last step, GNSS error mean east/north m, steps spent turning round,
        #: side of the turn, last corrected heading deg, calm and agreeing steps of the settling end), (14, P)
        self._fs: FloatArray = np.zeros((_k.N_FLOAT_ROWS, n))
        #: int state rows (edge, direction ±1, node crossed in the step or −1, resampling parent), (4, P)
        self._st: IntArray = np.zeros((4, n), dtype=np.int64)
        fs, st = self._fs, self._st
        st[_k.EDGE] = edge
        fs[_k.OFF] = np.clip(off[pick] + jitter, 0.0, graph.edge_length_m[edge])
        st[_k.DIR] = np.where(self.rng.random(n) < 0.5, 1, -1)
        heading, motion = config.heading, config.motion
        fs[_k.BIAS] = np.clip(
            self.rng.normal(0.0, heading.bias_init_sigma_deg, n), -heading.bias_max_deg, heading.bias_max_deg
        )
        if motion.scale_prior == "uniform":
            fs[_k.SCALE] = self.rng.uniform(self.scale_lo, self.scale_hi, n)
        else:
            fs[_k.SCALE] = np.clip(
                scale_centre * (1.0 + self.rng.normal(0.0, motion.scale_init_sigma, n)), self.scale_lo, self.scale_hi
            )
        if motion.gait_init_sigma > 0:
            gait = self.rng.normal(motion.gait_init_mean, motion.gait_init_sigma, n)
            fs[_k.GAIT] = np.clip(gait, -motion.gait_max, motion.gait_max)
        fs[_k.EFF] = fs[_k.SCALE]
        fs[_k.W] = 1.0 / n
        st[_k.VIA] = -1
        st[_k.PARENT] = np.arange(n)
        # consecutive poorly explained steps (re-lock); with the adaptive count, the particles active
        self._ctr = np.array([0, n] if config.particles.adapt_min > 0 else [0], dtype=np.int64)
        self._rs = _k.seed_state(int(self.rng.integers(0, 2**63 - 1)))  # the kernel's own generator
        self._gf, self._gi, self._dims = _k.pack_graph(graph)
        self._par = _k.params(config, n, self.scale_lo, self.scale_hi)
        self._cadence = CadenceTracker(config.motion.cadence_ref_hz, config.motion.cadence_window_steps)
        self._gnss_var_m2 = math.nan  # per-axis variance of the slow GNSS error estimate (nan: no fix yet)
        self._gnss_t_s = math.nan  # time of the last fix used
        # the slow error's 2 x 2 covariance, wider along a straight (None: isotropic, gnss_along_inflate 1)
        self._along = AlongTrackGnss(config.gnss) if config.gnss.gnss_along_inflate > 1.0 else None

    # ----------------------------------------------------------------------------- state
    @property
    def edge(self) -> IntArray:
        """(P,) undirected edge index of every particle (a view of the state: do not modify)."""
        row: IntArray = self._st[_k.EDGE]
        return row

    @property
    def dir(self) -> IntArray:
        """(P,) +1 walking u -> v, −1 v -> u."""
        row: IntArray = self._st[_k.DIR]
        return row

    @property
    def via(self) -> IntArray:
        """(P,) node index crossed during the last step, −1 if none."""
        row: IntArray = self._st[_k.VIA]
        return row

    @property
    def off(self) -> FloatArray:
        """(P,) offset from the edge's u end, metres."""
        row: FloatArray = self._fs[_k.OFF]
        return row

    @property
    def bias(self) -> FloatArray:
        """(P,) heading bias (PDR − true), degrees."""
        row: FloatArray = self._fs[_k.BIAS]
        return row

    @property
    def scale(self) -> FloatArray:
        """(P,) step-length scale (true / PDR length)."""
        row: FloatArray = self._fs[_k.SCALE]
        return row

    @property
    def dist(self) -> FloatArray:
        """(P,) distance walked since the start, metres."""
        row: FloatArray = self._fs[_k.DIST]
        return row

    @property
    def n_active(self) -> int:
        """Particles stepped in the last step (the adaptive count, ``MatchConfig.particles.adapt_min``; all of
        them without it); the columns from it on have weight 0."""
        return int(self._ctr[1]) if self._ctr.size > 1 else int(self._fs.shape[1])

    @property
    def logw(self) -> FloatArray:
        """(P,) log of the normalised weights (a new array)."""
        with np.errstate(divide="ignore"):
            out: FloatArray = np.log(self._fs[_k.W])
        return out

    @property
    def weights(self) -> FloatArray:
        """(P,) normalised particle weights (a view of the state: do not modify)."""
        row: FloatArray = self._fs[_k.W]
        return row

    # ----------------------------------------------------------------------------- helpers
    def _systematic(self, w: FloatArray, n: int) -> IntArray:
        c = np.cumsum(w)
        c[-1] = 1.0
        u = (self.rng.random() + np.arange(n)) / n
        return np.minimum(np.searchsorted(c, u, side="left"), w.size - 1).astype(np.int64)

    def position(self) -> FloatArray:
        """(P, 2) east/north metres of every particle."""
        return self.g.point(self.edge, self.off)

    def travel_bearing(self) -> FloatArray:
        """(P,) bearing (degrees) each particle is walking along."""
        off = np.clip(self.off, 0.0, self.g.edge_length_m[self.edge])
        return self.g.travel_bearing(self.edge, off, self.dir)

    def record(self, hist: History, row: int, parent: IntArray, loglik: float) -> None:
        """Store the current state as ``row`` of ``hist``."""
        _k.record(
            self._fs,
            self._st,
            row,
            hist.edge,
            hist.off_m,
            hist.dir,
            hist.via,
            hist.bias_deg,
            hist.scale,
            hist.dist_m,
            hist.weight,
            hist.parent,
            np.asarray(parent, dtype=np.int64),
            self.n_active,
        )
        hist.loglik[row] = loglik

    # ------------------------------------------------------------------------------ update
    def step(
        self,
        length_m: float,
        heading_deg: float,
        ahead_deg: float,
        fix_xy: FloatArray | None = None,
        fix_sigma_m: float = float("nan"),
        t_s: float | None = None,
        pause: bool = False,
        unseen_m: float = 0.0,
    ) -> tuple[IntArray, float]:
        """Advance every particle by one PDR step; return (parent indices, log mean likelihood).

        ``heading_deg`` is the step's PDR heading, ``ahead_deg`` the mean PDR heading of the next few steps
        (used to choose exits at nodes), ``fix_xy`` an optional GNSS fix (east/north metres) with standard
        deviation ``fix_sigma_m``; ``t_s`` the step's time (seconds), from which the filter follows the
        cadence for its gait-slope step-length model (without it the model is off for this step) and the
        decay of the slow GNSS error between fixes (without it a fix counts as independent); ``pause`` the
        walker stood still after this step (the next one came more than ``pause_min_s`` later), which
        favours particles just before an intersection (``MatchConfig.pause_*``); ``unseen_m`` the metres (PDR
        scale) the walker may have walked unseen before this step, over a pause of the phone's sensors, which
        each particle adds with its own draw of spread ``unseen_walk_sd``. The parent array is the
        filter's own (valid until the next step).
        """
        fx = fy = var = math.nan
        gain = decay = 0.0
        aniso = ISOTROPIC
        if self._along is not None:
            self._along.push_heading(heading_deg)
        if fix_xy is not None and math.isfinite(fix_sigma_m):
            fx, fy = float(fix_xy[0]), float(fix_xy[1])
            var, gain, decay = self._gnss_update(float(fix_sigma_m), t_s)
            if self._along is not None and t_s is not None and math.isfinite(t_s):
                bias = float(np.dot(self.weights, self.bias))
                aniso, decay = self._along.update(float(fix_sigma_m), float(t_s), bias)
        loglik = _k.step(
            self._fs,
            self._st,
            self._ctr,
            self._gf,
            self._gi,
            self._dims,
            self._par,
            self._rs,
            float(length_m),
            float(heading_deg),
            float(ahead_deg),
            fx,
            fy,
            var,
            gain,
            decay,
            aniso,
            self._cadence.push(t_s),
            bool(pause),
            float(unseen_m),
        )
        row: IntArray = self._st[_k.PARENT]
        return row, float(loglik)

    def _gnss_update(self, sigma_m: float, t_s: float | None) -> tuple[float, float, float]:
        """(innovation variance m², Kalman gain, decay of the error means) of a fix with standard deviation
        ``sigma_m`` at ``t_s``, and the common variance of the slow GNSS error after it (per axis).

        The slow part (share ``gnss_bias_share`` of σ²) is a first-order Gauss-Markov process with time
        constant ``gnss_bias_tau_s``: between fixes Δt apart the means decay by φ = exp(−Δt/τ) and the
        variance becomes φ²P + (1 − φ²)σ_b²; the first fix starts from P = σ_b², b = 0. A fix without a time
        counts as independent (variance σ², no gain) and leaves the state as it was."""
        share = self.cfg.gnss.gnss_bias_share
        var_slow = share * sigma_m * sigma_m
        var_white = (1.0 - share) * sigma_m * sigma_m
        if t_s is None or not math.isfinite(t_s):
            return sigma_m * sigma_m, 0.0, 0.0  # no time: an independent fix
        if math.isfinite(self._gnss_var_m2) and math.isfinite(self._gnss_t_s):
            phi = math.exp(-max(float(t_s) - self._gnss_t_s, 0.0) / self.cfg.gnss.gnss_bias_tau_s)
            prior = phi * phi * self._gnss_var_m2 + (1.0 - phi * phi) * var_slow
        else:
            phi, prior = 0.0, var_slow
        s = prior + var_white
        gain = prior / s
        self._gnss_var_m2 = (1.0 - gain) * prior
        self._gnss_t_s = float(t_s)
        return s, gain, phi

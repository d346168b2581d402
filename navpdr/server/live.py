"""A live navigation session, without HTTP: walk-format batches in, the session state out.

:class:`LiveSession` chains the causal PDR (:class:`navpdr.pdr.stream.StreamPdr`), the online matcher
(:class:`navpdr.matching.online.MatchSession`, started at the first good GNSS fix) and, when the session has a
destination, the route guide (:class:`navpdr.navigation.guidance.Guide`, the route planned from the first
matched position). The matcher gets each step's fix as the stream PDR gives it out: with the receiver's
learned smoothing undone once a refit has judged it so (:mod:`navpdr.pdr.stream`, item 7; the model and the
judgement are in ``self.pdr.to_json()``, ``gnss_delay`` and ``gnss_receiver``; ``gnss_undo_receiver=false`` in
the matcher's config gives them as recorded). The fixes before that judgement went to the matcher as
recorded and taught it a step scale from a trailing track, so when the judgement brings a new undone model
the session **re-matches its past**: a fresh matcher is fed the steps so far with the good fixes so far undone
offline-style (delay included), then takes over; answers already given are not given again
(:meth:`LiveSession._maybe_rematch`, ``rematches``; up to :data:`MAX_REMATCH_STEPS` steps). When the stream PDR
first learns the phone's forward axis from walking and it is far from the axis the steps used until then (a
phone in a pocket: reversed headings), the matcher **starts again** at the latest good fix (``restarts``).
Everything it does is deterministic, so replaying the same batches gives the same state: that is how a
restarted server resumes a session.

:func:`parse_batch` reads one batch (walk-format CSV text with its header row) and :meth:`LiveSession.check`
refuses a batch that does not continue the walk, both before anything changes.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from navpdr.errors import InputError, NavpdrError, WalkFormatError
from navpdr.geo import LocalFrame
from navpdr.matching import MatchConfig
from navpdr.matching.confidence import sensor_pause_warnings
from navpdr.matching.online import MatchSession, OnlineStep
from navpdr.navigation.guidance import Guidance, Guide, GuideConfig, PdrHeading, Posterior
from navpdr.navigation.route import RoutePoint, plan_route, snap
from navpdr.network.walknetwork import WalkNetwork
from navpdr.pdr.stream import StreamPdr, StreamPdrConfig, StreamStep
from navpdr.walk import Positions, Stream, Walk, read_walk, walk_from_text

#: Steps over which the walking speed for the guide's predicted arrival is taken (more than the matcher's lag).
LEAD_STEPS = 8
#: The newest stream PDR steps kept for the guide's heading test (``GuideConfig.off_route_heading_*``): more
#: than its window of metres past a route node at the shortest step lengths, plus the matcher's lag.
HEADING_STEPS = 96

#: Most steps a re-match replays (about 1.5 ms of CPU each): beyond, the past is no longer re-matched when the
#: receiver model changes (a latency bound, not an accuracy choice; the GNSS minute of a walk is ~120 steps).
MAX_REMATCH_STEPS = 600
#: The live matcher's past is re-matched when the stream PDR's step length moves the step-scale prior's centre by
#: more than this share of it (half the prior's spread, ``scale_init_sigma`` 0.1): a closer centre the GNSS fixes
#: correct anyway, and each re-match replays the walk so far (reasoning, not tuned).
CENTRE_CHANGE = 0.05

#: The live matcher starts again when the stream PDR's first forward axis learned from walking turns the heading
#: by more than this many heading-bias prior spreads (``bias_init_sigma_deg``, 20°: 60°) from the axis the steps
#: used until then (reasoning: 3 sigmas, beyond what the matcher's bias takes up; a reversed pocket phone is 180°).
AXIS_RESTART_SIGMAS = 3.0

#: Where batches are parsed (a RAM disk when there is one).
_TMP = "/dev/shm" if os.path.isdir("/dev/shm") and os.access("/dev/shm", os.W_OK) else None


def parse_batch(body: bytes, *, part: bool = True) -> Walk:
    """One batch of walk-format CSV (header row first, optional ``#`` metadata lines) as a Walk; WalkFormatError
    with what is wrong (the messages name the batch, not a file). Plain numeric batches are read in memory
    (:func:`navpdr.walk.walk_from_text`), anything else by :func:`navpdr.walk.read_walk`: the same rows and
    the same messages either way. ``part`` (a session's batch): its rows may all be GNSS fixes, with no
    accelerometer sample (:attr:`navpdr.walk.Walk.part`); False for a whole walk."""
    if not body.strip():
        raise WalkFormatError("empty batch: send walk-format CSV rows with the header row")
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if text is not None:
        try:
            walk = walk_from_text(text, "batch", part=part)  # plain numbers: in memory, half read_walk's CPU
        except NavpdrError as exc:
            raise WalkFormatError(str(exc)) from None
        if walk is not None:
            return walk
    return _read_batch_file(body, part)


def _read_batch_file(body: bytes, part: bool = True) -> Walk:
    """:func:`parse_batch` through a temporary file and :func:`navpdr.walk.read_walk` (any CSV pandas reads)."""
    fd, name = tempfile.mkstemp(suffix=".csv", dir=_TMP)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(body)
        try:
            return read_walk(name, part=part)
        except NavpdrError as exc:
            raise WalkFormatError(str(exc).replace(name, "batch")) from None
        except (ValueError, UnicodeError) as exc:
            raise WalkFormatError(f"batch: not readable walk-format CSV ({exc})") from None
    finally:
        Path(name).unlink(missing_ok=True)


def merge_walks(parts: list[Walk]) -> Walk:
    """The batches of a walk, in order, as one Walk (the metadata of the first)."""

    def streams(name: str) -> Stream | None:
        got = [getattr(w, name) for w in parts if getattr(w, name) is not None and len(getattr(w, name))]
        if not got:
            return None
        return Stream(np.concatenate([s.t_s for s in got]), np.vstack([s.xyz for s in got]), got[0].name)

    def positions(name: str) -> Positions | None:
        got = [getattr(w, name) for w in parts if getattr(w, name) is not None and len(getattr(w, name))]
        if not got:
            return None
        cat = np.concatenate
        return Positions(cat([p.t_s for p in got]), cat([p.lat_deg for p in got]), cat([p.lon_deg for p in got]),
                         cat([p.acc_m for p in got]), got[0].name)  # fmt: skip

    steps = [w.ref_steps_t_s for w in parts if w.ref_steps_t_s is not None]
    acc = streams("acc")
    if acc is None:
        raise WalkFormatError("the session's batches hold no accelerometer samples: nothing to match")
    return Walk(
        acc=acc, gyro=streams("gyro"), mag=streams("mag"), gnss=positions("gnss"), ref=positions("ref"),
        ref_steps_t_s=np.concatenate(steps) if steps else None, meta=dict(parts[0].meta),
    )  # fmt: skip


@dataclass
class _Ends:
    """The last timestamp of each stream so far (seconds), to refuse a batch that goes back in time."""

    t: float = -math.inf
    group: dict[str, float] = field(default_factory=dict)


class LiveSession:
    """One walker's session on ``network``: feed batches with :meth:`feed`, read :meth:`state` (``config`` the
    matcher's settings, ``guide_config`` the route guide's)."""

    def __init__(
        self,
        session_id: str,
        network: WalkNetwork,
        destination: tuple[float, float] | None = None,
        config: MatchConfig | None = None,
        guide_config: GuideConfig | None = None,
    ) -> None:
        self.id = session_id
        self.network = network
        self.cfg = config or MatchConfig()
        self.guide_cfg = guide_config or GuideConfig()
        self.dest: RoutePoint | None = None if destination is None else snap(network, *destination)
        self.pdr: StreamPdr | None = None
        self.match: MatchSession | None = None
        self.guide: Guide | None = None
        self.guidance: Guidance | None = None
        self.seq = -1
        self.ends = _Ends()
        self.steps = 0
        self.dropped_steps = 0  # steps before the first good fix: nowhere to place them
        #: the matcher started again when the stream PDR first learned the phone's forward axis from walking
        #: (:meth:`_match_step`): the steps before carried another axis's headings
        self.restarts: list[dict[str, Any]] = []
        self._axis_learned = False
        self._start: tuple[float, float, float, float] | None = None  # the fix the matcher started at
        self.last: OnlineStep | None = None
        self.last_fix: tuple[float, float, float, float] | None = None  # t, lat, lon, acc
        self.raw: list[tuple[float, float]] = []  # dead-reckoned positions (lat, lon) per matched step
        self.matched: list[tuple[float, float]] = []
        self._raw_en = (0.0, 0.0)
        self._frame: LocalFrame | None = None
        self.has_mag = True
        self._match_s = 0.0
        self.timing: dict[str, float] = {}
        self._pushed: list[tuple[float, float]] = []  # (t_s, length_m) of the last steps given to the matcher
        #: (t_s, heading_deg, length_m) of the last HEADING_STEPS steps given to the matcher (the stream PDR's)
        self._recent: deque[tuple[float, float, float]] = deque(maxlen=HEADING_STEPS)
        #: (t_s, length_m, heading_deg, unseen_s, fix) of every step given to the matcher, while a re-match may
        #: replay them
        self._history: list[tuple[float, float, float, float, tuple[float, float, float] | None]] | None = []
        self._receiver: tuple[float, float] | None = None  # the (delay, τ) the matcher's past was matched with
        self._low_pass_seen = False  # the receiver was judged to low-pass its fixes at some time (undone or not)
        self._centre: float | None = None  # the step-scale prior's centre the matcher was started with (None: 1)
        #: re-matches of the past made for a new receiver model or step length (:meth:`_maybe_rematch`), the
        #: steps they replayed
        self.rematches: list[dict[str, Any]] = []

    # ---------------------------------------------------------------------------------------- input
    def check(self, batch: Walk) -> None:
        """Raise WalkFormatError unless ``batch`` continues the walk (no stream goes back in time)."""
        if batch.t_start_s < self.ends.t:
            raise WalkFormatError(
                f"batch starts at t = {batch.t_start_s:g} s, before the previous batch's last row at {self.ends.t:g} s"
            )
        for name in ("acc", "gyro", "mag", "gnss", "ref"):
            s = getattr(batch, name)
            if s is not None and len(s) and name in self.ends.group and float(s.t_s[0]) <= self.ends.group[name]:
                raise WalkFormatError(
                    f"batch {name} samples start at t = {float(s.t_s[0]):g} s, not after the previous batch's "
                    f"last {name} sample at {self.ends.group[name]:g} s"
                )

    def feed(self, seq: int, batch: Walk) -> dict[str, Any]:
        """Take batch number ``seq`` (already checked) and return the new state."""
        if self.pdr is None:
            pdr_cfg = StreamPdrConfig(undo_receiver=self.cfg.gnss.gnss_undo_receiver)  # the fixes the matcher gets
            self.pdr = StreamPdr(pdr_cfg, start_time=batch.start_time)
        if self.ends.group.get("acc") is None and len(batch.acc):  # the first batch with sensor rows says it
            self.has_mag = batch.mag is not None and len(batch.mag) > 0
        self.ends.t = max(self.ends.t, batch.t_end_s)
        for name in ("acc", "gyro", "mag", "gnss", "ref"):
            s = getattr(batch, name)
            if s is not None and len(s):
                self.ends.group[name] = float(s.t_s[-1])
        if batch.gnss is not None and len(batch.gnss):
            g = batch.gnss
            assert g.acc_m is not None
            self.last_fix = (float(g.t_s[-1]), float(g.lat_deg[-1]), float(g.lon_deg[-1]), float(g.acc_m[-1]))
        t0, self._match_s = time.perf_counter(), 0.0
        for step in self.pdr.feed(batch):
            self._step(step)
        total = time.perf_counter() - t0
        self.seq = seq
        #: wall seconds of the last batch's stream PDR and of its matching and guidance (for Server-Timing)
        self.timing = {"pdr": total - self._match_s, "match": self._match_s}
        return self.state()

    def _step(self, step: StreamStep) -> None:
        t0 = time.perf_counter()
        try:
            self._match_step(step)
        finally:
            self._match_s += time.perf_counter() - t0

    def _match_step(self, step: StreamStep) -> None:
        assert self.pdr is not None
        self.steps += 1
        if self.match is None:
            first = self.pdr.first_fix
            if first is None or step.t_s <= first[0]:
                self.dropped_steps += 1
                return
            self._start_matcher(first)
        elif self._axis_turned() and self._history is not None:
            # the steps so far carried the headings of an axis not learned from walking and far from the learned
            # one (reversed for a phone in a pocket): the matcher starts again at the latest good fix
            self.restarts.append({"t_s": round(step.t_s, 3), "steps_before": len(self._history),
                                  "axis_turn_deg": round(float(self.pdr.axis_turn_deg or 0.0), 1)})  # fmt: skip
            self._start_matcher(self._latest_fix(step.t_s))
        self._axis_learned |= self.pdr.cal.forward_learned
        assert self.match is not None
        self._maybe_rematch()
        h = math.radians(step.heading_deg)
        self._raw_en = (self._raw_en[0] + step.length_m * math.sin(h), self._raw_en[1] + step.length_m * math.cos(h))
        assert self._frame is not None
        la, lo = self._frame.to_latlon(*self._raw_en)
        self.raw.append((float(la), float(lo)))
        self._pushed = [*self._pushed[-(LEAD_STEPS - 1) :], (step.t_s, step.length_m)]
        self._recent.append((step.t_s, step.heading_deg, step.length_m))
        if self._history is not None:
            self._history.append((step.t_s, step.length_m, step.heading_deg, step.unseen_s, step.fix))
            if len(self._history) > MAX_REMATCH_STEPS:
                self._history = None
        try:
            f_lat, f_lon, f_acc = step.fix or (None, None, None)
            answers = self.match.push(step.t_s, step.length_m, step.heading_deg, f_lat, f_lon, f_acc, step.unseen_s)
        except InputError:
            return
        post = None
        if answers and self.dest is not None:
            now = self.match.posterior()
            post = Posterior(now.edge, now.offset_m, now.weight)
        for a in answers:
            self._answer(a, post)

    def _axis_turned(self) -> bool:
        """The stream PDR has just learned the phone's forward axis from walking for the first time, and it is
        more than :data:`AXIS_RESTART_SIGMAS` times the matcher's heading-bias prior spread
        (``bias_init_sigma_deg``) from the axis the steps so far used: a heading offset no bias the matcher
        learns will take up."""
        assert self.pdr is not None
        if self._axis_learned or not self.pdr.cal.forward_learned or self.pdr.axis_turn_deg is None:
            return False
        return self.pdr.axis_turn_deg > AXIS_RESTART_SIGMAS * self.cfg.heading.bias_init_sigma_deg

    def _start_matcher(self, start: tuple[float, float, float, float]) -> None:
        """A fresh :class:`MatchSession` started at the fix ``start`` (t_s, lat, lon degrees, accuracy m), its
        past (``_history``) empty, the dead-reckoned track from there."""
        assert self.pdr is not None
        self._start = start
        t0, lat0, lon0, acc0 = start
        self.match = MatchSession(self.network, lat0, lon0, t0_s=t0, start_acc_m=acc0, config=self.cfg,
                                  step_scale_centre=self._centre)  # fmt: skip
        self._history = []
        self._frame = self.pdr.frame
        assert self._frame is not None
        e0, n0 = self._frame.to_enu(lat0, lon0)
        self._raw_en = (float(e0), float(n0))

    def _latest_fix(self, t_s: float) -> tuple[float, float, float, float]:
        """The latest good fix before ``t_s`` seconds (t_s, lat, lon degrees, accuracy m); the first fix when
        none is kept."""
        assert self.pdr is not None and self.pdr.first_fix is not None
        g = self.pdr.good_fixes()
        k = int(np.searchsorted(g.t_s, t_s, side="left")) - 1
        if k < 0 or g.acc_m is None:
            return self.pdr.first_fix
        return float(g.t_s[k]), float(g.lat_deg[k]), float(g.lon_deg[k]), float(g.acc_m[k])

    def _scale_centre(self) -> float | None:
        """The step-scale prior's centre that the stream PDR's step length says (its fit over the given length,
        the steps' own); None (the prior's own centre) before a fit determined one, when the steps carry the fit
        themselves, and from the time the receiver is first judged to low-pass its fixes on (for the rest of the
        session: the judgement can lapse later, the smoothing does not): the fit is made on the fixes as
        recorded, and a smoothed track's 10-s segments gave fits 20-45 % off on the stress walks."""
        assert self.pdr is not None
        fitted = self.pdr.cal.step_length_m
        if self.pdr.cfg.fit_step_length or not math.isfinite(fitted) or self._low_pass_seen:
            return None
        return float(fitted / self.pdr.cfg.default_step_length_m)

    def _maybe_rematch(self) -> None:
        """Match the past again, a fresh :class:`MatchSession` fed the steps so far, when the matcher's model of
        it changed: the stream PDR's receiver judgement has a new undone model (delay, τ), whose fixes the
        past then takes undone by the offline rule (:func:`navpdr.matching.receiver.judge_receiver`, the delay
        too: the past's steps can take a fix for the time it describes), or its step-length fit moves the
        step-scale prior's centre (:meth:`_scale_centre`) by more than :data:`CENTRE_CHANGE` from the one the
        matcher started with (a walker of 0.86-m steps is 1.23 times the steps' 0.7 m, 2.3 prior spreads
        off 1: live sessions lost such walks). Answers for steps already answered are not given again; the new
        session answers from then on. Beyond :data:`MAX_REMATCH_STEPS` steps, never; the receiver's with
        ``gnss_undo_receiver=false``, never."""
        assert self.pdr is not None and self.match is not None and self._frame is not None
        if self._history is None or not self._history:
            return
        rec = self.pdr.cal.receiver
        key = (float(rec["delay_s"]), float(rec["smoothing_s"])) if rec and rec["undone"] else None
        self._low_pass_seen |= rec is not None and float(rec.get("smoothing_s") or 0.0) > 0.0  # undone or not
        centre = self._scale_centre()
        new_receiver = key is not None and key != self._receiver
        new_centre = abs((centre or 1.0) / (self._centre or 1.0) - 1.0) > CENTRE_CHANGE
        if not (new_receiver or new_centre):
            return
        per_step = self._undone_fixes() if key is not None else {}
        if per_step is None:  # no undone fixes after all: the past stays as it was matched
            return
        self._receiver = key if key is not None else self._receiver
        self._centre = centre if new_centre else self._centre
        t0, lat0, lon0, acc0 = self._start or (math.nan, math.nan, math.nan, math.nan)
        new = MatchSession(self.network, lat0, lon0, t0_s=t0, start_acc_m=acc0, config=self.cfg,
                           step_scale_centre=self._centre)  # fmt: skip
        done = self.last.t_s if self.last is not None else -math.inf
        for j, (t, length, heading, unseen, fix) in enumerate(self._history):
            f_lat, f_lon, f_acc = (per_step.get(j) if key is not None else fix) or (None, None, None)
            try:
                answers = new.push(t, length, heading, f_lat, f_lon, f_acc, unseen)
            except InputError:
                continue
            answers = [a for a in answers if a.t_s > done + 1e-9]
            post = None
            if answers and self.dest is not None:
                now = new.posterior()
                post = Posterior(now.edge, now.offset_m, now.weight)
            for a in answers:
                self._answer(a, post)
        self.match = new
        self.rematches.append({"t_s": round(float(self._history[-1][0]), 3), "delay_s": None if key is None else key[0],
                               "smoothing_s": None if key is None else key[1],
                               "scale_centre": None if self._centre is None else round(self._centre, 4),
                               "steps": len(self._history)})  # fmt: skip

    def _undone_fixes(self) -> dict[int, tuple[float, float, float]] | None:
        """The good fixes so far with the receiver's model undone (:func:`~navpdr.matching.receiver.judge_receiver`),
        by the step of the history that takes each (step k takes those with t_{k-1} < t_fix <= t_k, the last
        wins); None when the rule undoes nothing."""
        from navpdr.matching.receiver import judge_receiver

        assert self.pdr is not None and self._frame is not None and self._history is not None
        lag = self.pdr.cal.gnss_delay
        undone, _ = judge_receiver(None if lag is None else lag.to_json(), self.pdr.good_fixes(), self._frame)
        if undone is None:
            return None
        ts = np.array([h[0] for h in self._history])
        k = np.searchsorted(ts, undone.t_s, side="left")
        assert undone.acc_m is not None
        return {int(j): (float(la), float(lo), float(a)) for j, la, lo, a in
                zip(k, undone.lat_deg, undone.lon_deg, undone.acc_m, strict=True) if j < ts.size}  # fmt: skip

    def _answer(self, a: OnlineStep, post: Posterior | None = None) -> None:
        self.last = a
        self.matched.append((a.lat_deg, a.lon_deg))
        if self.dest is None:
            return
        if self.guide is None:
            here = RoutePoint(a.edge, a.offset_m, a.lat_deg, a.lon_deg, 0.0)
            try:
                self.guide = Guide(self.network, plan_route(self.network, here, self.dest), self.guide_cfg)
            except NavpdrError:
                return
        lead, speed = self._lead(a.t_s)
        self.guidance = self.guide.update(a.edge, a.offset_m, a.support, post, lead, speed, self._heading(a))

    def _heading(self, a: OnlineStep) -> PdrHeading:
        """The newest stream PDR steps with the answer's heading bias taken off (ENU, degrees from true north),
        for the guide's heading test."""
        rows = np.asarray(self._recent, dtype=np.float64).reshape(-1, 3)
        return PdrHeading(rows[:, 0], (rows[:, 1] - a.bias_deg) % 360.0, rows[:, 2], float(a.t_s))

    def _lead(self, t_answered_s: float) -> tuple[float, float]:
        """(metres the PDR has walked since the answered step, the walking speed over the last steps in m/s):
        how far the walker is probably ahead of the matcher's answer, which comes a few steps late."""
        lead = sum(length for t, length in self._pushed if t > t_answered_s + 1e-9)
        if len(self._pushed) < 2:
            return lead, 0.0
        span = self._pushed[-1][0] - self._pushed[0][0]
        walked = sum(length for _, length in self._pushed[1:])
        return lead, walked / span if span > 0 else 0.0

    # ---------------------------------------------------------------------------------------- output
    def state(self) -> dict[str, Any]:
        """``{session_id, seq, t_s, steps, position, street, heading_deg, confidence, decisions, guidance,
        warnings}`` (see docs/server.md)."""
        a = self.last
        warnings: list[str] = []
        position: dict[str, Any] | None = None
        if a is not None:
            sigma = None
            if self.last_fix is not None and a.t_s - self.last_fix[0] <= 5.0 and math.isfinite(self.last_fix[3]):
                sigma = round(self.last_fix[3], 1)
            position = {"lat": round(a.lat_deg, 7), "lon": round(a.lon_deg, 7), "sigma_m": sigma}
        elif self.last_fix is not None:
            acc = self.last_fix[3]
            position = {"lat": round(self.last_fix[1], 7), "lon": round(self.last_fix[2], 7),
                        "sigma_m": round(acc, 1) if math.isfinite(acc) else None}  # fmt: skip
            warnings.append("not matched yet: the position is the latest GNSS fix")
        if self.pdr is not None and self.pdr.frame is None:
            warnings.append("waiting for a good GNSS fix (accuracy <= 20 m) to place the walk and calibrate")
        if self.dropped_steps:
            warnings.append(f"{self.dropped_steps} steps before the first good GNSS fix were not matched")
        if not self.has_mag:
            warnings.append("no magnetometer rows: the heading is unknown")
        if self.pdr is not None and self.pdr.frozen:
            warnings.append("GNSS lost: the PDR calibration is frozen")
        warnings.extend(self.doubts())
        if self.dest is not None and self.guide is None and a is not None:
            warnings.append("no walkable route from here to the destination")
        return {
            "session_id": self.id,
            "seq": self.seq,
            "t_s": None if self.pdr is None or not math.isfinite(self.pdr.t_s) else round(self.pdr.t_s, 3),
            "steps": self.steps,
            "position": position,
            "street": None if a is None else a.street,
            "heading_deg": None if a is None else round(a.heading_deg, 1),
            "confidence": None if a is None else round(a.support, 3),
            "decisions": self.decisions(),
            "guidance": None if self.guidance is None else self.guidance.to_json(),
            "warnings": warnings,
        }

    def doubts(self) -> list[str]:
        """The warnings that say the answer may be wrong, each once: the stream PDR's (a posture change whose
        walking offset was not determined, a pause of the phone's sensors over 2 s) and the matcher's own over
        the steps so far (:meth:`MatchSession.assessment`: evidence flat between hypotheses, steps the path
        leaves unexplained, a long stretch without GNSS or a turn, a decision the particles do not hold), as
        ``navpdr match`` gives them offline. The rest of the state's warnings are the session's status."""
        out: list[str] = []
        if self.pdr is not None:
            out.extend(self.pdr.warnings)
            out.extend(sensor_pause_warnings(self.pdr.sensor_gaps))
        if self.match is not None:
            out.extend(self.match.assessment().warnings)
        return out

    def decisions(self) -> list[dict[str, Any]]:
        """The turn decisions so far as the matcher now has them (:meth:`MatchSession.decisions`: revised where
        it changed its mind, and the whole past's after a re-match; none from before a restart, ``restarts``),
        JSON as ``navpdr match --json``'s."""
        return [] if self.match is None else [d.to_json() for d in self.match.decisions()]

    def view(self) -> dict[str, Any]:
        """What the /view page draws: the graph around the walker, the route, the raw and matched tracks."""
        pts = self.matched[-1:] or self.raw[-1:]
        if not pts and self.last_fix is not None:
            pts = [(self.last_fix[1], self.last_fix[2])]
        lines: list[list[list[float]]] = []
        net = self.network
        if pts:
            xy = net.from_latlon([pts[-1][0]], [pts[-1][1]])
            _, edges, _ = net.edges_within(xy, 300.0)
            for e in edges.tolist()[:2000]:
                c = np.asarray(shapely.get_coordinates(net.edge_geoms[e]))
                la, lo = net.to_latlon(c)
                lines.append([[round(float(p), 7), round(float(q), 7)] for p, q in zip(la, lo, strict=True)])
        route = None if self.guide is None else [[round(p, 7), round(q, 7)] for p, q in self.guide.route.path_latlon]
        return {
            "graph": lines,
            "route": route,
            "raw": [[round(p, 7), round(q, 7)] for p, q in self.raw],
            "matched": [[round(p, 7), round(q, 7)] for p, q in self.matched],
            "state": self.state(),
        }

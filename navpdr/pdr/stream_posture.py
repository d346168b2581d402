"""The stream PDR's walking offset after a posture change (hand to pocket), learned causally.

The batch ``fusion`` PDR's rule (:func:`navpdr.pdr.walking_direction.posture_offsets`), fed from the past only:

1. A handling span has (provisionally) ended when the handling monitor's latest window is clear of it
   (:attr:`~navpdr.pdr.activity.HandlingMonitor.ended_span`), :data:`~navpdr.pdr.activity.HOP_S` after its
   end. Gravity-up over the :data:`~navpdr.pdr.activity.POSTURE_SIDE_S` before the span and over that hop
   after it (:func:`~navpdr.pdr.activity.posture_sides`, :func:`~navpdr.pdr.activity.posture_change_deg`)
   tells a provisional posture change: the heading filter restarts there, as ``fusion`` restarts it at the
   span's end. Once :data:`~navpdr.pdr.activity.POSTURE_SIDE_S` after the span have come, the same test on
   the full sides confirms the change, or withdraws it (the offset before is back).
2. Back in a posture held before (:func:`~navpdr.pdr.walking_direction.held_before`, judged on the full
   sides): its offset again.
3. In a new posture the walking direction of the steps over the
   :data:`~navpdr.pdr.walking_direction.POSTURE_SIDE_WALK_S` before the span is carried across it: steps after
   the change go out with that direction until the steps after it determine the new offset
   (:func:`~navpdr.pdr.walking_direction.carried_offset`: at least
   :data:`~navpdr.pdr.walking_direction.POSTURE_MIN_STEPS` steps, spreads within
   :data:`~navpdr.pdr.walking_direction.POSTURE_MAX_SPREAD_DEG`); then with device heading + that offset,
   refined on each step until :data:`~navpdr.pdr.walking_direction.POSTURE_SIDE_WALK_S` after the span. Not
   determined by then (or the side before already spread or short): the offset before is kept, and a warning
   says so.

Steps already out are never revised. A refit of the calibration (GNSS good) supersedes all this
(:meth:`CausalPosture.reset`). Units: seconds (the walk's time base), degrees clockwise from true north.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from navpdr.pdr.activity import HOP_S, POSTURE_CHANGE_DEG, POSTURE_SIDE_S, posture_change_deg, posture_sides
from navpdr.pdr.walking_direction import (
    POSTURE_MAX_SPREAD_DEG,
    POSTURE_MIN_STEPS,
    POSTURE_SIDE_WALK_S,
    PostureOffset,
    carried_offset,
    circular_mean_spread,
    held_before,
)
from navpdr.walk import Stream

FloatArray = npt.NDArray[np.float64]
#: Most posture warnings kept in the state (the latest).
MAX_WARNINGS = 5


@dataclass
class _Change:
    """A posture change under way: the span (seconds), from when it is known (``known_s``), gravity-up before,
    the offset before (degrees), the carried walking direction (None: the side before does not determine it),
    the steps after it (times, true device headings), and the offset learned so far (None: not determined)."""

    span: tuple[float, float]
    known_s: float
    up_before: FloatArray
    offset_before: float
    walked_deg: float | None
    before: tuple[FloatArray, FloatArray]  # (times, walking direction − offset before) of the side before
    after_t: list[float] = field(default_factory=list)
    after_dev: list[float] = field(default_factory=list)
    learned: PostureOffset | None = None
    confirmed: bool = False


class CausalPosture:
    """Per-step walking offset of a stream PDR across posture changes (see the module docstring). ``rows``
    gives the PDR's 50 Hz buffer (columns: t, acc xyz, …) on which gravity's sides are judged."""

    def __init__(self, rows: Callable[[], FloatArray]) -> None:
        self._rows = rows
        self._recent: deque[tuple[float, float]] = deque()  # (t, walking direction out) of the latest steps
        self.reset()
        self.warnings: list[str] = []
        self.records: list[PostureOffset] = []

    def reset(self) -> None:
        """Forget the postures and any change under way (a new calibration learned against GNSS); the steps
        already out are kept (the side before a change)."""
        self.offset_deg: float | None = None  # the offset in use when not the calibration's
        self._known: list[tuple[FloatArray, float]] = []
        self._change: _Change | None = None
        self._seen_end = -math.inf

    def _acc(self) -> Stream:
        rows = self._rows()
        return Stream(rows[:, 0], rows[:, 1:4], "acc")

    def on_batch(self, ended: tuple[float, float] | None, calibrated_deg: float) -> float | None:
        """After the handling monitor took a batch: ``ended`` the span whose handling ended (or None). Returns
        the time (seconds) at which to restart the heading filter, on a provisional posture change."""
        if ended is None or ended[1] <= self._seen_end:
            return None
        self._seen_end = ended[1]
        acc = self._acc()
        sides = posture_sides(acc, ended, after_s=HOP_S)
        if sides is None or posture_change_deg(*sides) < POSTURE_CHANGE_DEG:
            return None
        ch = self._change
        same = ch is not None and ch.span[0] == ended[0]  # the span grew: the side before is the same
        current = ch.offset_before if same and ch is not None else self._current(calibrated_deg)
        before = ch.before if same and ch is not None else self._before(ended[0], current)
        walked = None
        if before[0].size >= POSTURE_MIN_STEPS:
            mean, spread = circular_mean_spread(before[1] + current)
            walked = mean if spread <= POSTURE_MAX_SPREAD_DEG else None
        self._change = _Change(ended, ended[1] + HOP_S, sides[0], current, walked, before)
        return ended[1] + HOP_S

    def _current(self, calibrated_deg: float) -> float:
        return calibrated_deg if self.offset_deg is None else self.offset_deg

    def _before(self, a: float, current: float) -> tuple[FloatArray, FloatArray]:
        """The side before a span starting at ``a``: step times and walking direction − ``current``."""
        side = [(t, h) for t, h in self._recent if a - POSTURE_SIDE_WALK_S <= t < a]
        t = np.array([s[0] for s in side], dtype=np.float64)
        return t, np.array([s[1] for s in side], dtype=np.float64) - current

    def heading(self, t_s: float, decided_s: float, device_deg: float, calibrated_deg: float) -> float:
        """The walking direction (degrees) of a step at ``t_s`` decided at ``decided_s`` whose true device heading
        is ``device_deg``; ``calibrated_deg`` the calibration's walking offset."""
        ch = self._change
        if ch is not None and decided_s >= ch.known_s:
            if not ch.confirmed and decided_s >= ch.span[1] + POSTURE_SIDE_S:
                self._confirm(ch)
            ch = self._change
        out: float
        if ch is None or decided_s < ch.known_s:
            out = device_deg + self._current(calibrated_deg)
        else:
            out = self._through_change(ch, t_s, device_deg)
        self._recent.append((t_s, out % 360.0))
        while self._recent and self._recent[0][0] < t_s - 2 * POSTURE_SIDE_WALK_S:
            self._recent.popleft()
        return out % 360.0

    def _confirm(self, ch: _Change) -> None:
        """The full sides are in: confirm the change (or withdraw it); back in a posture held before, its offset."""
        sides = posture_sides(self._acc(), ch.span)
        if sides is None or posture_change_deg(*sides) < POSTURE_CHANGE_DEG:
            self._change, self.offset_deg = None, ch.offset_before  # not a posture change after all
            return
        ch.confirmed = True
        if not self._known:
            self._known.append((sides[0], ch.offset_before))
        ch.up_before = sides[1]  # from now on, the posture after it
        held = held_before(ch.span, sides[1], self._known, POSTURE_CHANGE_DEG)
        if held is not None:
            self._settle(ch, held, remember=False)

    def _through_change(self, ch: _Change, t_s: float, device_deg: float) -> float:
        """A step after the change: carried direction, or device heading + the offset learned on the steps after."""
        b = ch.span[1]
        if t_s > b + POSTURE_SIDE_WALK_S and ch.confirmed:
            self._settle(ch, ch.learned or self._undetermined(ch))
            return device_deg + float(self.offset_deg if self.offset_deg is not None else ch.offset_before)
        if ch.known_s < t_s <= b + POSTURE_SIDE_WALK_S:
            ch.after_t.append(t_s)
            ch.after_dev.append(device_deg)
            if ch.walked_deg is not None:
                rec = carried_offset(ch.span, np.r_[ch.before[0], ch.after_t], np.r_[ch.before[1], ch.after_dev],
                                     ch.offset_before)  # fmt: skip
                ch.learned = rec if rec.determined else ch.learned
        if ch.walked_deg is None:  # nothing to carry: the offset before, until the change is settled
            return device_deg + ch.offset_before
        if ch.learned is None:
            return ch.walked_deg
        return device_deg + ch.learned.offset_deg

    def _undetermined(self, ch: _Change) -> PostureOffset:
        """The record of a change whose offset after it was not determined (the offset before is kept)."""
        t = np.r_[ch.before[0], ch.after_t]
        dev = np.r_[ch.before[1], ch.after_dev]
        rec = carried_offset(ch.span, t, dev, ch.offset_before)
        if rec.determined:  # determined only on a later subset: not agreed on the steps as they came
            rec = PostureOffset(ch.span, ch.offset_before, False, rec.steps, rec.spread_deg,
                                "the steps after it never agreed: the offset before is kept")  # fmt: skip
        return rec

    def _settle(self, ch: _Change, rec: PostureOffset, remember: bool = True) -> None:
        """The change is over: its offset in use from now on, a new posture remembered (``remember``), a warning
        when the offset was not determined."""
        self._change = None
        self.records = [*self.records[-MAX_WARNINGS:], rec]
        self.offset_deg = rec.offset_deg
        if rec.determined and remember:
            self._known.append((ch.up_before, rec.offset_deg))
        if not rec.determined:
            a, b = ch.span
            self.warnings = [*self.warnings[-(MAX_WARNINGS - 1) :],
                             f"the phone changed posture at {a:.0f}-{b:.0f} s and the walking offset after it is "
                             f"not determined ({rec.note}): the offset before, {rec.offset_deg:.0f}°, is used; "
                             "headings may be offset"]  # fmt: skip

"""The PDR output every later stage reads: :class:`Track`, one row per detected step in a local ENU frame."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from navpdr._io import atomic_write
from navpdr.errors import InputError
from navpdr.geo import LocalFrame

FloatArray = npt.NDArray[np.float64]

TRACK_COLUMNS = ("t", "k", "e", "n", "lat", "lon", "heading_deg", "step_length_m")


@dataclass(frozen=True, eq=False)
class Track:
    """A dead-reckoned walk: per step k (1..K) its time, length, heading and the position after it.

    * ``t_s`` (K,) seconds, the walk's time base: when step k was detected;
    * ``step_length_m`` (K,) metres; ``heading_deg`` (K,) walking direction, degrees clockwise from true north;
    * ``e_m``, ``n_m`` (K,) east/north metres in ``frame`` of the position reached by step k;
    * ``frame`` the local frame whose origin (0, 0) is the start position (the start fix, see
      ``PdrConfig.track_start``), reached at ``t0_s``;
    * ``start_acc_m`` horizontal accuracy of that start position (metres; nan when unknown);
    * ``info`` free-form numbers and labels about how the track was made (calibration, method);
    * ``sensor_gaps_s`` the pauses of the phone's sensors (seconds: last sample before, first after, see
      :meth:`navpdr.walk.Walk.sensor_gaps`) over which no step was counted: the walker may have walked on.
    """

    t_s: FloatArray
    step_length_m: FloatArray
    heading_deg: FloatArray
    e_m: FloatArray
    n_m: FloatArray
    frame: LocalFrame
    t0_s: float = 0.0
    start_acc_m: float = float("nan")
    info: Mapping[str, Any] = field(default_factory=dict)
    sensor_gaps_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        for name in ("t_s", "step_length_m", "heading_deg", "e_m", "n_m"):
            object.__setattr__(self, name, np.ascontiguousarray(np.asarray(getattr(self, name), dtype=np.float64)))
        k = self.t_s.size
        if not all(getattr(self, n).shape == (k,) for n in ("step_length_m", "heading_deg", "e_m", "n_m")):
            raise InputError("track arrays must all have one value per step")
        if k > 1 and np.any(np.diff(self.t_s) <= 0):
            raise InputError("track step times must be strictly increasing")
        object.__setattr__(self, "info", dict(self.info))
        object.__setattr__(self, "sensor_gaps_s", tuple((float(a), float(b)) for a, b in self.sensor_gaps_s))

    def __len__(self) -> int:
        return int(self.t_s.size)

    @classmethod
    def from_steps(
        cls,
        t_s: npt.ArrayLike,
        step_length_m: npt.ArrayLike,
        heading_deg: npt.ArrayLike,
        frame: LocalFrame,
        t0_s: float = 0.0,
        start_acc_m: float = float("nan"),
        info: Mapping[str, Any] | None = None,
        sensor_gaps_s: Sequence[tuple[float, float]] = (),
    ) -> Track:
        """Build a track with the study's ENU step model: e(k) = e(k−1) + W(k)·sin ψ(k), n likewise with cos."""
        w = np.asarray(step_length_m, dtype=np.float64)
        psi = np.radians(np.asarray(heading_deg, dtype=np.float64))
        e = np.cumsum(w * np.sin(psi))
        n = np.cumsum(w * np.cos(psi))
        return cls(
            np.asarray(t_s, dtype=np.float64),
            w,
            np.degrees(psi) % 360.0,
            e,
            n,
            frame,
            t0_s,
            start_acc_m,
            info or {},
            tuple(sensor_gaps_s),
        )

    @property
    def distance_m(self) -> float:
        """Sum of step lengths, metres."""
        return float(self.step_length_m.sum())

    def positions_en(self, include_start: bool = False) -> FloatArray:
        """(K, 2) east/north metres after each step; with ``include_start`` a (K+1, 2) array starting at (0, 0)."""
        en = np.column_stack([self.e_m, self.n_m])
        return np.vstack([[0.0, 0.0], en]) if include_start else en

    def latlon(self) -> tuple[FloatArray, FloatArray]:
        """Latitude and longitude (degrees) of the position after each step."""
        return self.frame.to_latlon(self.e_m, self.n_m)

    def write_csv(self, path: str | os.PathLike[str]) -> None:
        """Write one row per step: t, k, e, n, lat, lon, heading_deg, step_length_m (atomically)."""
        lat, lon = self.latlon()
        k = np.arange(1, len(self) + 1)
        with atomic_write(path) as fh:
            fh.write(f"# origin_lat: {self.frame.lat0_deg!r}\n# origin_lon: {self.frame.lon0_deg!r}\n")
            fh.write(f"# t0_s: {self.t0_s!r}\n")
            fh.write(",".join(TRACK_COLUMNS) + "\n")
            table = np.column_stack([self.t_s, k, self.e_m, self.n_m, lat, lon, self.heading_deg, self.step_length_m])
            np.savetxt(fh, table, fmt=["%.3f", "%d", "%.3f", "%.3f", "%.8f", "%.8f", "%.2f", "%.3f"], delimiter=",")

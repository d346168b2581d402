"""Walks without GNSS that start at a known point (an entrance, a QR code): ``navpdr match --start LAT,LON``.

The PDR in front of the matcher learns its step length and walking offset from GNSS; an indoor recording has
none. Here the walker says where they start and, optionally, which way they set off and how long their steps
are, and the fusion PDR's GNSS-free stages dead-reckon from there:

* steps: the robust detector, less phone handling (:func:`navpdr.pdr.fusion.walked_steps`);
* heading, with ``start_heading_deg`` (the direction the walker sets off in, degrees from true north) and a
  gyroscope: the gyro's heading changes (:func:`navpdr.pdr.attitude.attitude_track` with the magnetometer
  switched off), turned so that the first :data:`START_HEADING_STEPS` steps point that way. Indoors, where
  these walks are, the magnetometer is disturbed and cannot be calibrated without GNSS, while a phone gyro
  drifts by about a degree over a few minutes;
* heading, without ``start_heading_deg``: the magnetometer fitted without GNSS (the walk's declared
  ``mag_calibration_s`` window, else the whole walk; WMM intensity and dip at the start point) and fused with
  the gyro, declination from the World Magnetic Model, the device heading taken as the walking direction (a
  phone held flat in front); refused when no fit is determined;
* step length: ``step_length_m`` for every step (default :data:`DEFAULT_STEP_LENGTH_M`); the matcher's
  step-scale estimate corrects it, as it does a GNSS-learned one.

The track starts at the start point when walking starts, with accuracy ``start_acc_m``; the matcher then has
nothing but the steps and the map.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from navpdr.errors import CalibrationError, ConfigError
from navpdr.geo import LocalFrame
from navpdr.pdr.step_models import DEFAULT_STEP_LENGTH_M
from navpdr.track import Track
from navpdr.walk import Stream, Walk

if TYPE_CHECKING:
    from navpdr.matching.config import MatchConfig
    from navpdr.matching.network import MatchNetwork
    from navpdr.matching.result import MatchResult
#: Steps over which ``start_heading_deg`` is taken to hold (the walker sets off straight).
START_HEADING_STEPS = 8


def parse_lat_lon(text: str, what: str = "--start") -> tuple[float, float]:
    """``"LAT,LON"`` (degrees) -> (lat, lon); :class:`ConfigError` on anything else."""
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{what} takes LAT,LON in degrees, e.g. 53.5409,10.0048; got {text!r}") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 <= lat <= 90 and -180 <= lon <= 180):
        raise ConfigError(f"{what} {text}: latitude must lie in [-90, 90] and longitude in [-180, 180] degrees")
    return lat, lon


def start_track(
    walk: Walk,
    lat_deg: float,
    lon_deg: float,
    *,
    start_heading_deg: float | None = None,
    step_length_m: float | None = None,
    start_acc_m: float = 3.0,
) -> Track:
    """Dead-reckon ``walk`` without GNSS from the start point (degrees), see the module docstring."""
    from navpdr.pdr.attitude import attitude_track
    from navpdr.pdr.declination import UNDATED_EPOCH, wmm_field
    from navpdr.pdr.fusion import ATT_RATE_HZ, DEFAULT_OPTIONS, calibrate_magnetometer, walked_steps
    from navpdr.pdr.run import declared_mag_window

    length = DEFAULT_STEP_LENGTH_M if step_length_m is None else float(step_length_m)
    if not (math.isfinite(length) and 0.2 <= length <= 1.5):
        raise ConfigError(f"--step-length must be a step in metres between 0.2 and 1.5, got {step_length_m}")
    if start_heading_deg is not None and not math.isfinite(start_heading_deg):
        raise ConfigError(f"--start-heading must be a compass bearing in degrees, got {start_heading_deg}")
    if not (math.isfinite(start_acc_m) and start_acc_m > 0):
        raise ConfigError(f"the start accuracy must be a positive number of metres, got {start_acc_m}")
    if walk.mag is None or len(walk.mag) == 0:
        raise CalibrationError("the walk has no magnetometer samples; PDR needs mx, my, mz for heading")
    steps = walked_steps(walk)
    if steps.count < 2:
        raise CalibrationError("fewer than two steps detected; is this a walk?")

    t_walk = float(steps.t_s[0]) - float(np.median(np.diff(steps.t_s)))
    tau_s = float(DEFAULT_OPTIONS["time_constant_s"])
    fit = None
    decl_east = 0.0
    if start_heading_deg is not None and walk.gyro is not None and len(walk.gyro):

        def no_mag(t_s: Any, up: Any, m: Any) -> Any:
            return np.zeros(np.size(t_s), dtype=bool)

        att = attitude_track(walk.acc, walk.mag, walk.gyro, no_mag, ATT_RATE_HZ, tau_s, start_s=t_walk)
    else:
        when = walk.start_time or UNDATED_EPOCH  # a fixed date: the same walk, the same headings
        decl_east, incl_deg, field_ut, _ = wmm_field(lat_deg, lon_deg, when)
        declared = declared_mag_window(walk)
        whole = (float(walk.mag.t_s[0]), float(walk.mag.t_s[-1]) + 1e-9)
        fit, notes = calibrate_magnetometer(walk, declared or whole, field_ut, incl_deg, "window")
        if fit is None and declared is not None:
            fit, more = calibrate_magnetometer(walk, whole, field_ut, incl_deg, "window")
            notes += more
        if fit is None:
            raise CalibrationError(
                "the magnetometer cannot be calibrated without GNSS (" + "; ".join(notes) + "): give "
                "--start-heading DEG, the direction you set off in, to dead-reckon on the gyroscope"
            )
        mag = Stream(walk.mag.t_s, fit.apply(walk.mag.xyz), "mag")
        att = attitude_track(walk.acc, mag, walk.gyro, None, ATT_RATE_HZ, tau_s, start_s=t_walk)
    iv = np.diff(steps.t_s, prepend=t_walk)
    heading = (att.at(steps.t_s - np.minimum(iv, 1.0) / 2) + decl_east) % 360.0
    offset = 0.0
    if start_heading_deg is not None:
        first = np.radians(heading[:START_HEADING_STEPS])
        mean = math.degrees(math.atan2(float(np.sin(first).sum()), float(np.cos(first).sum())))
        offset = (float(start_heading_deg) - mean + 180.0) % 360.0 - 180.0
    info: dict[str, Any] = {
        "method": "start",
        "start": [lat_deg, lon_deg],
        "start_heading_deg": start_heading_deg,
        "walking_offset_deg": round(offset, 2),
        "step_length_m": length,
        "heading": "gyro from the start heading" if fit is None else f"magnetometer ({fit.kind}) and gyro",
    }
    return Track.from_steps(
        steps.t_s,
        np.full(steps.count, length),
        (heading + offset) % 360.0,
        LocalFrame(float(lat_deg), float(lon_deg)),
        t_walk,
        start_acc_m,
        info,
        walk.sensor_gaps(),
    )


def match_from_start(
    walk: Walk,
    network: MatchNetwork,
    config: MatchConfig,
    lat_deg: float,
    lon_deg: float,
    *,
    start_heading_deg: float | None = None,
    step_length_m: float | None = None,
    online: bool = False,
) -> MatchResult:
    """Match ``walk`` from the start point (degrees) without GNSS: :func:`start_track`, then the offline matcher
    (or the online one), with the match's confidence and warnings and its error vs ``ref_*`` when present."""
    from navpdr.matching.confidence import assess
    from navpdr.matching.match import error_vs_ref, match_track
    from navpdr.matching.online import match_track_online

    track = start_track(walk, lat_deg, lon_deg, start_heading_deg=start_heading_deg, step_length_m=step_length_m)
    if online:
        res = match_track_online(track, network, walk.gnss, config).result
    else:
        res = match_track(track, network, walk.gnss, config)
    verdict = assess(res, None, gnss_until_s=None)
    res = replace(res, confidence=verdict.confidence, warnings=verdict.warnings)
    return res if walk.ref is None else replace(res, error_m=error_vs_ref(res, walk.ref))

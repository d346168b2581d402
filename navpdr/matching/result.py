"""What the matcher returns: plain dataclasses with ``to_json()`` (lat/lon degrees, metres, seconds)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt


@dataclass(frozen=True)
class PathSegment:
    """One edge of the matched path, walked from ``from_node`` to ``to_node`` (OSM ids).

    ``edge`` is the WalkNetwork edge index, ``street`` its label; ``step_from``..``step_to`` the PDR steps
    (1-based, inclusive) that ended on it and ``t_from_s``..``t_to_s`` their times (seconds, walk time base;
    an edge crossed within one step has ``step_from`` == ``step_to``; step 0 is the start); ``length_m``
    the edge length. A segment that ends or starts with turning back mid-edge has −1 for that node.
    """

    edge: int
    street: str
    from_node: int
    to_node: int
    step_from: int
    step_to: int
    t_from_s: float
    t_to_s: float
    length_m: float

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class TurnDecision:
    """A decision at an intersection (node of degree >= 3), in the simulator's truth schema.

    ``t`` seconds and ``step`` (1-based) of the step during which the node was passed; ``node`` its OSM id;
    ``lat``/``lon`` degrees; ``turn`` a class of :mod:`navpdr.navigation.turns`; ``angle_deg`` the signed
    change of direction (positive right); ``confidence`` 0..1, the particle weight supporting the branch
    taken, read ``confidence_lag_steps`` after the decision.
    """

    t: float
    step: int
    node: int
    lat: float
    lon: float
    turn: str
    angle_deg: float
    from_street: str
    onto_street: str
    confidence: float

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class MatchResult:
    """The matched walk.

    Per step k = 1..K (arrays of length K): ``t_s`` seconds, ``lat_deg``/``lon_deg`` matched position,
    ``edge`` edge index, ``offset_m`` metres from the edge's u end, ``street`` label, ``bias_deg`` and
    ``scale`` of the matched hypothesis, ``support`` share of particle weight on the matched edge and
    direction; ``raw_lat_deg``/``raw_lon_deg`` the PDR track. ``heading_bias_deg`` and ``scale`` summarise
    the estimates (median over the walk, degrees PDR − true, and true/PDR step length); ``error_m``
    (optional) holds matched and raw PDR error statistics against the walk's ``ref_*`` rows.
    """

    decisions: list[TurnDecision]
    path: list[PathSegment]
    t_s: npt.NDArray[np.float64]
    lat_deg: npt.NDArray[np.float64]
    lon_deg: npt.NDArray[np.float64]
    edge: npt.NDArray[np.int64]
    offset_m: npt.NDArray[np.float64]
    street: list[str]
    edge_nodes: npt.NDArray[np.int64]  # (K, 2) OSM ids of the matched edge's (u, v)
    bias_deg: npt.NDArray[np.float64]
    step_scale: npt.NDArray[np.float64]
    support: npt.NDArray[np.float64]
    raw_lat_deg: npt.NDArray[np.float64]
    raw_lon_deg: npt.NDArray[np.float64]
    start_lat_deg: float
    start_lon_deg: float
    start_street: str
    start_heading_deg: float
    heading_bias_deg: float
    scale: float
    distance_m: npt.NDArray[np.float64]  # (K,) metres walked along the matched path after each step
    error_m: dict[str, Any] | None = None
    info: dict[str, Any] = field(default_factory=dict)
    confidence: float | None = None  # 0..1, see navpdr.matching.confidence
    warnings: tuple[str, ...] = ()  # one line each: why the match may be wrong

    def __len__(self) -> int:
        return int(self.t_s.size)

    def positions_json(self) -> list[dict[str, Any]]:
        """One dict per step: step, t, lat, lon, edge, edge_nodes, offset_m, street, bias_deg, scale, support,
        raw_lat, raw_lon (the PDR position)."""
        rows = zip(
            self.t_s.tolist(),
            self.lat_deg.tolist(),
            self.lon_deg.tolist(),
            self.edge.tolist(),
            self.edge_nodes.tolist(),
            np.round(self.offset_m, 3).tolist(),
            self.street,
            np.round(self.bias_deg, 2).tolist(),
            np.round(self.step_scale, 4).tolist(),
            np.round(self.support, 3).tolist(),
            self.raw_lat_deg.tolist(),
            self.raw_lon_deg.tolist(),
            strict=True,
        )
        return [
            {
                "step": k,
                "t": t,
                "lat": round(la, 8),
                "lon": round(lo, 8),
                "edge": e,
                "edge_nodes": en,
                "offset_m": off,
                "street": st,
                "bias_deg": b,
                "scale": s,
                "support": sp,
                "raw_lat": round(rla, 8),
                "raw_lon": round(rlo, 8),
            }
            for k, (t, la, lo, e, en, off, st, b, s, sp, rla, rlo) in enumerate(rows, start=1)
        ]

    def to_json(self) -> dict[str, Any]:
        """``{decisions, path, positions, heading_bias_deg, scale, start, info, confidence, warnings, error_m?}``."""
        out: dict[str, Any] = {
            "decisions": [d.to_json() for d in self.decisions],
            "path": [p.to_json() for p in self.path],
            "positions": self.positions_json(),
            "heading_bias_deg": round(self.heading_bias_deg, 2),
            "scale": round(self.scale, 4),
            "start": {
                "lat": self.start_lat_deg,
                "lon": self.start_lon_deg,
                "street": self.start_street,
                "heading_deg": round(self.start_heading_deg, 1),
            },
            "info": self.info,
            "confidence": self.confidence,
            "warnings": list(self.warnings),
        }
        if self.error_m is not None:
            out["error_m"] = self.error_m
        return out

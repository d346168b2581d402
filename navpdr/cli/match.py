"""``navpdr match WALK --map MAP`` (streets walked, turn-by-turn) and ``navpdr score MATCH.json TRUTH.json``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from navpdr.cli._common import MAX_SEED, WARNINGS, finite, fmt, print_json, warning_list
from navpdr.cli._progress import progress
from navpdr.cli.app import app

if TYPE_CHECKING:
    from navpdr.matching import MatchConfig
    from navpdr.matching.result import MatchResult
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import PdrConfig
    from navpdr.walk import Walk


#: The options of ``navpdr match`` (one alias each, so that the command's signature stays short).
WalkArg = Annotated[Path, typer.Argument(help="A walk CSV in the navpdr walk format.")]
MapOpt = Annotated[Path, typer.Option("--map", help="A walk graph (.graphml), e.g. maps/kusatsu.graphml.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print {decisions, path, positions, …} as JSON.")]
GeojsonOpt = Annotated[
    Path | None, typer.Option("--geojson", help="Write raw PDR track, matched path and decisions here.")
]
PlotOpt = Annotated[Path | None, typer.Option("--plot", help="Draw them on the map: FILE.png or FILE.html.")]
ParticlesOpt = Annotated[
    int | None,
    typer.Option(
        "--particles",
        max=200_000,
        help="Number of particles, 10..200000 (default: the library's MatchConfig.particles.n_particles).",
    ),
]
RunsOpt = Annotated[
    int | None,
    typer.Option(
        "--runs",
        max=20,
        help="Filter runs made, 1..20 (seeds SEED, SEED+1, …), the one with the best evidence kept (default: the "
        "library's MatchConfig.runs.min_runs, 3; 1 is about three times faster and less accurate).",
    ),
]
SeedOpt = Annotated[
    int, typer.Option("--seed", min=0, max=MAX_SEED, help="Seed of the matcher's random generator, 0..2^32-1.")
]
OnlineOpt = Annotated[
    bool, typer.Option("--online", help="Feed the steps one at a time to the online matcher (lag 3 steps).")
]
MethodOpt = Annotated[
    str,
    typer.Option(
        "--method",
        help="PDR method: fusion (default; one step length per walk, the matcher learns the rest) or paper.",
    ),
]
CalibrateUntilOpt = Annotated[
    float | None,
    typer.Option(
        "--calibrate-until",
        min=0.0,
        callback=finite,
        help="PDR uses GNSS until this time (s, >= 0); as for `navpdr track`.",
    ),
]
TrackStartOpt = Annotated[
    str | None,
    typer.Option(
        "--track-start",
        help="Where the PDR track starts: walk_start (fusion's default; the matcher uses the calibration "
        "window's GNSS and turns) or calibration_end (paper's default: the study's last fix of the window).",
    ),
]
GaitPriorOpt = Annotated[
    str | None,
    typer.Option(
        "--gait-prior",
        help="MEAN,SD of the walker's gait slope (relative step-length change per Hz of cadence), e.g. "
        "learned from their earlier walks by `navpdr gait-prior`: the filter's gait prior, and offline the "
        "step-scale refit before the first and after the last turn (align_refit).",
    ),
]
PauseShareOpt = Annotated[
    float | None,
    typer.Option(
        "--pause-share",
        help="Share of the walker's pauses (gaps over 2 s between steps) made just before an intersection, "
        "0..1 (default: the library's MatchConfig.pauses.pause_node_share, 0.5); 0 turns the pause cue off.",
    ),
]
CornerRadiusOpt = Annotated[
    float | None,
    typer.Option(
        "--corner-radius",
        help="Radius (metres, 0..10) on which the walker rounds the bends the path makes at a node, e.g. 1.5 "
        "on an indoor corridor graph (default: the library's MatchConfig.corners.corner_radius_m, 0: corners as "
        "drawn).",
    ),
]
StartOpt = Annotated[
    str | None,
    typer.Option(
        "--start",
        help="LAT,LON (degrees) where a walk without GNSS starts (an entrance, a QR code): the PDR "
        "dead-reckons from there without GNSS (navpdr.matching.start).",
    ),
]
StartHeadingOpt = Annotated[
    float | None,
    typer.Option(
        "--start-heading",
        help="With --start: the direction the walker sets off in (degrees from true north); the heading "
        "then comes from the gyroscope, indoors more reliable than an uncalibrated magnetometer.",
    ),
]
ConfigOpt = Annotated[
    str | None,
    typer.Option(
        "--config",
        help="Matcher settings by field name, KEY=VALUE,KEY=VALUE (any field of the library's MatchConfig, "
        "e.g. n_particles=500,min_runs=1; applied after the options above).",
    ),
]
StepLengthOpt = Annotated[
    float | None,
    typer.Option(
        "--step-length",
        help="With --start: the walker's step length in metres (default 0.7); the matcher refines the scale.",
    ),
]


@app.command("match")
def match_cmd(
    walk: WalkArg,
    map_path: MapOpt,
    json_out: JsonOpt = False,
    geojson: GeojsonOpt = None,
    plot: PlotOpt = None,
    particles: ParticlesOpt = None,
    runs: RunsOpt = None,
    seed: SeedOpt = 0,
    online: OnlineOpt = False,
    method: MethodOpt = "fusion",
    calibrate_until: CalibrateUntilOpt = None,
    track_start: TrackStartOpt = None,
    gait_prior: GaitPriorOpt = None,
    pause_share: PauseShareOpt = None,
    corner_radius: CornerRadiusOpt = None,
    start: StartOpt = None,
    start_heading: StartHeadingOpt = None,
    step_length: StepLengthOpt = None,
    config: ConfigOpt = None,
) -> None:
    """Dead-reckon WALK (fusion PDR; --method paper) and match it onto MAP: streets walked and every turn decision."""
    from navpdr._io import check_outputs, output_transaction
    from navpdr.matching.export import check_plot_path, write_geojson
    from navpdr.matching.export import plot as plot_match
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.walk import read_walk

    cfg = _match_config(seed, particles, gait_prior, pause_share, runs, corner_radius).overridden(config or "")
    pdr_cfg = matching_pdr_config(method, calibrate_until, track_start)
    if plot is not None:
        check_plot_path(plot)
    if start is None and (start_heading is not None or step_length is not None):
        from navpdr.errors import ConfigError

        raise ConfigError("--start-heading and --step-length go with --start LAT,LON (a walk without GNSS)")
    check_outputs(("--geojson", geojson), ("--plot", plot), inputs=(walk, map_path))
    with progress("match", 4) as step:
        step("reading the walk")
        w = read_walk(walk)
        step("loading the map")
        net = WalkNetwork.load(map_path)
        step("dead-reckoning and matching")
        res = _matched(w, net, cfg, pdr_cfg, online, _Start(start, start_heading, step_length))
        step("writing the outputs")
        with output_transaction():  # both outputs, or neither
            if geojson is not None:
                write_geojson(res, geojson)
            if plot is not None:
                plot_match(res, net, plot, w.ref)
    if json_out:
        print_json(res.to_json())
        return
    _print_match(res, net, online)


@dataclass(frozen=True)
class _Start:
    """``--start LAT,LON`` (None: the walk's GNSS places the start), ``--start-heading`` (degrees from true
    north) and ``--step-length`` (metres)."""

    at: str | None
    heading_deg: float | None
    step_length_m: float | None


def _match_config(
    seed: int,
    particles: int | None,
    gait_prior: str | None,
    pause_share: float | None,
    runs: int | None,
    corner_radius: float | None,
) -> MatchConfig:
    """The :class:`MatchConfig` ``navpdr match``'s options ask for (the library's defaults where not given)."""
    from navpdr.matching import MatchConfig

    cfg = MatchConfig(seed=seed) if particles is None else MatchConfig(seed=seed).updated(n_particles=particles)
    if gait_prior is not None:
        cfg = _with_gait_prior(cfg, gait_prior)
    if pause_share is not None:
        cfg = cfg.updated(pause_node_share=pause_share)
    if runs is not None:
        cfg = cfg.updated(min_runs=runs, max_runs=max(runs, cfg.runs.max_runs))
    if corner_radius is not None:
        cfg = cfg.updated(corner_radius_m=corner_radius)
    return cfg


def _matched(
    w: Walk, net: WalkNetwork, cfg: MatchConfig, pdr_cfg: PdrConfig, online: bool, start: _Start
) -> MatchResult:
    """``w`` dead-reckoned and matched on ``net``: from ``start`` when given, else from its GNSS; offline, or
    step by step through the online session (``online``)."""
    if start.at is not None:
        from navpdr.matching.start import match_from_start, parse_lat_lon

        lat, lon = parse_lat_lon(start.at)
        return match_from_start(w, net, cfg, lat, lon, start_heading_deg=start.heading_deg,
                                step_length_m=start.step_length_m, online=online)  # fmt: skip
    if online:
        from navpdr.matching.online import match_walk_online

        return match_walk_online(w, net, cfg, pdr_cfg)[0]
    from navpdr.matching import match_walk

    return match_walk(w, net, cfg, pdr_cfg)[0]


def _print_match(res: MatchResult, net: WalkNetwork, online: bool) -> None:
    """``navpdr match``'s text output: the instructions, a summary line, the confidence and warnings (the
    input's, then the match's, as ``--json`` lists them), the online latency and the error vs ``ref_*``."""
    from navpdr.matching.text import format_instructions

    print(format_instructions(res, net))
    print(
        f"matched {len(res)} steps on {len(res.path)} edges, {len(res.decisions)} intersections passed; "
        f"heading bias {res.heading_bias_deg:+.1f}°, step scale {res.scale:.3f}"
    )
    shown = warning_list(WARNINGS.get(), res.warnings)  # as --json lists them: the input's, then the match's
    if res.confidence is not None:
        print(f"confidence {res.confidence:.2f}" + ("" if shown else "; no warnings"))
    for warning in shown:
        print(f"warning: {warning}")
    if online:
        o, lat = res.info["online"], res.info["online"]["latency_ms"]
        print(f"online, lag {o['lag_steps']} steps: update latency p50 {lat['p50']} ms, p99 {lat['p99']} ms")
    if res.error_m is not None:
        m, r = res.error_m["matched"], res.error_m["raw_pdr"]
        print(
            f"error vs reference ({res.error_m['steps']} steps): matched p50 {fmt(m['p50'])} m, "
            f"p95 {fmt(m['p95'])} m; raw PDR p50 {fmt(r['p50'])} m, p95 {fmt(r['p95'])} m"
        )


def _with_gait_prior(cfg: MatchConfig, text: str) -> MatchConfig:
    """``cfg`` matching under the gait-slope prior ``text`` = "MEAN,SD" (per Hz)."""
    from navpdr.errors import ConfigError
    from navpdr.matching.gait import with_gait_prior

    try:
        mean, sd = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"--gait-prior takes MEAN,SD in per Hz, e.g. 0.3,0.1; got {text!r}") from None
    return with_gait_prior(cfg, mean, sd)


@app.command("gait-prior")
def gait_prior_cmd(
    walks: Annotated[list[Path], typer.Argument(help="Two or more walk CSVs of the same walker.")],
    map_path: Annotated[Path, typer.Option("--map", help="The walk graph they were walked on (.graphml).")],
    rounds: Annotated[
        int, typer.Option("--rounds", min=1, max=10, help="Learning rounds, 1..10 (each matches every walk).")
    ] = 3,
    method: Annotated[str, typer.Option("--method", help="PDR method, as for `navpdr match`.")] = "fusion",
    json_out: Annotated[bool, typer.Option("--json", help="Print the prior as JSON.")] = False,
) -> None:
    """Learn a walker's gait-slope prior from their walks, for `navpdr match --gait-prior`."""
    from navpdr.matching.gait import learn_gait_prior
    from navpdr.matching.match import matching_pdr_config
    from navpdr.network.walknetwork import WalkNetwork
    from navpdr.pdr import run
    from navpdr.walk import read_walk

    n = len(walks)
    with progress("gait-prior", n + rounds * n) as step:
        step("loading the map")
        net = WalkNetwork.load(map_path)
        pdr_cfg = matching_pdr_config(method)
        read = [read_walk(path) for path in walks]  # every walk checked before the first is dead-reckoned
        tracks = []
        for i, (path, w) in enumerate(zip(walks, read, strict=True)):
            step(f"PDR of {path.name}", done=i)
            tracks.append((run(w, pdr_cfg).track, net, w.gnss))

        def matched(r: int, i: int) -> None:
            step(f"round {r}/{rounds}, walk {i}/{n}", done=n + (r - 1) * n + i - 1)

        prior = learn_gait_prior(tracks, rounds=rounds, progress=matched)
    if json_out:
        print_json(
            {"mean_per_hz": prior.mean_per_hz, "sd_per_hz": prior.sd_per_hz, "walks": prior.walks,
             "round_means": list(prior.round_means)}
        )  # fmt: skip
        return
    rounds_txt = ", ".join(f"{m:+.3f}" for m in prior.round_means)
    print(
        f"gait prior N({prior.mean_per_hz:+.3f}, {prior.sd_per_hz:.3f}) per Hz from {prior.walks} walks "
        f"(mean after each round: {rounds_txt})"
    )
    print(f"use: navpdr match WALK --map {map_path} --gait-prior {prior.mean_per_hz:.3f},{prior.sd_per_hz:.3f}")


@app.command("score")
def score_cmd(
    match: Annotated[Path, typer.Argument(help="Output of `navpdr match --json`.")],
    truth: Annotated[Path, typer.Argument(help="The simulator's truth JSON for the same walk.")],
    json_out: Annotated[bool, typer.Option("--json", help="Print the scores as JSON.")] = False,
    since: Annotated[
        float | None,
        typer.Option(
            "--since",
            min=0.0,
            callback=finite,
            help="Score only steps and decisions at or after this time (s, >= 0), e.g. GNSS loss.",
        ),
    ] = None,
) -> None:
    """Correct edge and street share, turn-decision precision/recall, matched position error."""
    from navpdr.errors import ConfigError
    from navpdr.matching.score import load_json, score_many

    if since is not None and not since >= 0:
        raise ConfigError(f"--since must be a time in seconds >= 0, got {since}")
    rep = score_many([(match.stem, load_json(match, "match file"), load_json(truth, "truth file"))], since)
    if json_out:
        print_json(rep.to_json())
        return
    w = rep.walks[0]
    print(f"steps           {w.steps}")
    print(f"correct edge    {fmt(100 * w.edge_correct, 1)} %")
    print(f"correct street  {fmt(100 * w.street_correct, 1)} %")
    print(
        f"decisions       precision {fmt(100 * w.precision, 1)} %, recall {fmt(100 * w.recall, 1)} % "
        f"({w.decisions_correct} correct of {w.decisions_matched} matched, {w.decisions_true} true)"
    )
    print(f"position error  p50 {fmt(w.error_p50_m)} m, p95 {fmt(w.error_p95_m)} m, max {fmt(w.error_max_m)} m")
    print(f"raw PDR error   p50 {fmt(w.raw_error_p50_m)} m, p95 {fmt(w.raw_error_p95_m)} m")

"""``navpdr batch WALK|DIR ... --map MAP --out DIR``: many walks matched on a Dask cluster (library: navpdr.batch)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from typing import Annotated

import typer

from navpdr.cli.app import app


@app.command("batch")
def batch_cmd(
    walks: Annotated[list[Path], typer.Argument(help="Walk CSVs, or folders whose *.csv files are walks.")],
    map_path: Annotated[Path, typer.Option("--map", help="The walk graph (.graphml) every walk is matched on.")],
    out: Annotated[
        Path,
        typer.Option("--out", help="Output folder: <walk>.json (as `navpdr match --json`), summary.csv, failures.csv."),
    ],
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: a local cluster).",
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="Worker processes of the local cluster (default: the CPUs navpdr may use)."),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Skip walks whose <walk>.json is already in --out; retry failed ones.")
    ] = False,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the matcher, as for `navpdr match --seed`.")] = 0,
    config: Annotated[
        str | None,
        typer.Option(
            "--config", help="Matcher settings KEY=VALUE,…, as for `navpdr match --config` (give the same on --resume)."
        ),
    ] = None,
) -> None:
    """Match many walks onto MAP on a Dask cluster: each walk's `navpdr match --json` in --out, summary and failures.

    Exits 1 when any walk failed (its one-line error is in failures.csv), 0 when all matched."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from navpdr._io import require_file
    from navpdr.batch import WalkOutcome, dashboard_link, find_walks, open_client, prepare_out, run_batch
    from navpdr.errors import ConfigError, MapError

    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be 1 or more, got {workers}")
    from navpdr.matching.config import MatchConfig

    MatchConfig(seed=seed).overridden(config or "")  # a bad --config ends here, before a cluster starts
    found = find_walks(walks, out)
    require_file(map_path, "map file", MapError)
    out_dir = prepare_out(out)
    err = Console(stderr=True)
    with open_client(scheduler, workers) as client:
        dash = dashboard_link(client) or "none (the scheduler serves none)"
        if scheduler is None and importlib.util.find_spec("bokeh") is None:
            dash += " (its pages need bokeh>=3.1: pip install bokeh)"
        print(f"navpdr: Dask scheduler {client.scheduler.address}, dashboard {dash}", file=sys.stderr)
        with Progress(
            TextColumn("matching"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[failed]} failed"),
            TimeRemainingColumn(), console=err, transient=False,
        ) as bar:  # fmt: skip
            task = bar.add_task("matching", total=None, failed=0)
            failed = 0

            def started(to_match: int, skipped: int) -> None:
                bar.update(task, total=to_match)
                if skipped:
                    bar.console.print(f"navpdr: --resume: {skipped} walks already done in {out_dir}")

            def advanced(outcome: WalkOutcome) -> None:
                nonlocal failed
                failed += outcome.error is not None
                bar.update(task, advance=1, failed=failed)

            try:
                report = run_batch(found, map_path, out_dir, client, seed, resume, started, advanced, config or "")
            except KeyboardInterrupt:
                bar.stop()
                print(f"navpdr: interrupted; the walks done are in {out_dir}, go on with --resume", file=sys.stderr)
                raise
    print(
        f"matched {report.matched} walks, {report.skipped} already done, {report.failed} failed: "
        f"{out_dir / 'summary.csv'}" + (f", {out_dir / 'failures.csv'}" if report.failed else "")
    )
    if report.failed:
        raise typer.Exit(1)

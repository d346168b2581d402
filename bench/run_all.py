"""All speed benchmarks in one run: PDR throughput, map load, matching, online matcher, peers, memory.

    python -m bench.run_all            # the full run: 100 walks per map, peers on the first 5 of each
    python -m bench.run_all --quick    # 3 walks per map (own small evaluation set), peers on 1 of each

Every measurement is its own subprocess pinned to one core with single-threaded BLAS/OpenMP (see
``bench/_measure.py``); peers run with the interpreter of ``bench/out/venv`` unless this one has them
(bench/README.md). Data: the fixed evaluation set with the phone flat (``python -m bench.evalset
--flat-only``, built on first use), and a simulated 1-hour 100 Hz walk for PDR throughput and memory.
Also the whole ``navpdr match --json`` process on a 1-hour walk (``bench.match_memory --minutes 60``) and
the unit scenarios over filter seeds (``bench.seed_robustness``). Prints a Markdown report with the
done-when targets of issues 22 and 8 and writes bench/out/run_all.json.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from bench._measure import BENCH_VENV_PYTHON, OUT, ROOT, machine, run_child

MAPS = ("kusatsu", "kyoto-station", "hieizan")
PEERS = ("leuvenmapmatching", "mappymatch")


def peer_python() -> str | None:
    """An interpreter that has both peers: this one, else bench/out/venv's; None when neither does."""
    if all(importlib.util.find_spec(p) is not None for p in PEERS):
        return sys.executable
    return str(BENCH_VENV_PYTHON) if BENCH_VENV_PYTHON.exists() else None


def git_state() -> dict[str, Any]:
    """HEAD commit and the uncommitted paths under navpdr/ (what the measured code was)."""

    def git(*args: str) -> str:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    dirty = [ln[3:] for ln in git("status", "--porcelain", "--", "navpdr").splitlines()]
    return {"head": git("rev-parse", "--short", "HEAD"), "dirty_navpdr": dirty}


def ensure_evalset(folder: Path, walks: int | None) -> str:
    """Build the flat evaluation set in ``folder`` unless its manifest exists; the manifest's SHA-256."""
    import hashlib

    man = folder / "manifest.json"
    if not man.exists():
        cmd = [sys.executable, "-m", "bench.evalset", "--flat-only", "--out", str(folder)]
        if walks is not None:
            cmd += ["--walks", str(walks)]
        print(f"building the evaluation set: {' '.join(cmd[1:])}", file=sys.stderr)
        subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
    return hashlib.sha256(man.read_bytes()).hexdigest()


def _f(x: Any, nd: int = 0, scale: float = 1.0) -> str:
    if x is None or isinstance(x, str):
        return "—" if x is None else x
    return f"{x * scale:,.{nd}f}"


def report(r: dict[str, Any]) -> str:
    """The Markdown report of a run_all result."""
    m, lines = r["machine"], []
    lines.append(f"# navpdr speed benchmarks ({r['date']})\n")
    lines.append(
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB; Python {m['python']}, numpy {m['numpy']}; "
        f"1-min load average at start {m['load_avg_1min']}. Each measurement: its own process, pinned to one core, "
        f"single-threaded BLAS. Evaluation set: `{r['evalset']}` (manifest sha256 {r['evalset_sha256'][:12]}…), "
        f"{r['walks_per_map']} walks per map. Wall = elapsed; CPU = the process's own CPU time. "
        f"Code: commit {r.get('git', {}).get('head', '?')}"
        + (f", uncommitted: {', '.join(r['git']['dirty_navpdr'])}" if r.get("git", {}).get("dirty_navpdr") else "")
        + ".\n"
    )
    p = r["pdr"]
    lines.append("## PDR throughput (paper PDR, 1-hour 100 Hz simulated walk)\n")
    if "error" in p:
        lines.append(f"failed: {p['error']}\n")
    else:
        w = p["walk"]
        lines.append(
            f"{w['duration_s'] / 60:.1f} min, {w['sensor_samples']:,} sensor samples (acc+gyro+mag, "
            f"{w['timestamps']:,} timestamps): best of {len(p['runs'])} runs {p['best_wall_s']:.3f} s wall, "
            f"{p['best_cpu_s']:.3f} s CPU → **{p['samples_per_s_wall'] / 1e6:.2f} M samples/s wall** "
            f"({p['samples_per_s_cpu'] / 1e6:.2f} M/s CPU; {p['timestamps_per_s_wall'] / 1e6:.2f} M timestamps/s). "
            f"PDR steps {p['pdr_steps']} (simulated truth {w['true_steps']}). Peak memory: tracemalloc "
            f"{p['tracemalloc_peak_mib']} MiB, process RSS {p['peak_rss_mib']} MiB (with the simulator).\n"
        )
    lines.append("## Maps and offline matching (navpdr, evaluation set)\n")
    lines.append(
        "| map | nodes | edges | load s | index s | walks | steps | steps/s wall | steps/s CPU | correct edge "
        "| decisions P / R | p95 m | peak RSS MiB |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in MAPS:
        x = r["match"].get(name, {})
        if "error" in x or not x:
            lines.append(f"| {name} | failed: {x.get('error', 'not run')} |" + " |" * 11)
            continue
        o = x["offline"]
        lines.append(
            f"| {name} | {x['nodes']} | {x['edges']} | {x['map_load_s']:.2f} | {x['map_index_s']:.3f} | {x['walks']} "
            f"| {x['steps']:,} | {_f(o['steps_per_s_wall'])} | {_f(o['steps_per_s_cpu'])} "
            f"| {_f(o['edge_correct'], 1, 100)} % | {_f(o['precision'], 1, 100)} / {_f(o['recall'], 1, 100)} % "
            f"| {_f(o['error_p95_m'], 1)} | {x['peak_rss_mib']} |"
        )
    h = r.get("match_hour", {})
    if h and "error" not in h:
        lines.append(
            f"\n1-hour walk (the PDR walk above, GNSS all along): {h['steps']} steps matched in "
            f"{h['wall_s']:.2f} s wall "
            f"({h['cpu_s']:.2f} s CPU, {h['steps_per_s_wall']:,.0f} steps/s); peak RSS {h['rss_peak_mib']:.0f} MiB "
            f"(of which {h['rss_before_match_mib']:.0f} MiB before matching: simulator, walk, map), tracemalloc peak "
            f"of the matching {h['tracemalloc_peak_mib']} MiB."
        )
        f = h.get("true_steps_track")
        if f:
            lines.append(
                f" The paper PDR finds about half the true steps of this walk; a track of all {f['steps']} true steps "
                f"(from its ref rows, no GNSS) matched in {f['cpu_s']:.2f} s CPU, "
                f"peak RSS {f['rss_peak_mib']:.0f} MiB, "
                f"tracemalloc peak {f['tracemalloc_peak_mib']} MiB.\n"
            )
    elif h:
        lines.append(f"\n1-hour walk: failed: {h['error']}\n")
    if any("offline_all_runs" in x for x in r["match"].values() if "error" not in x):
        lines.append(
            "\nOffline matching that always runs `max_runs` filters and keeps the best evidence (the rule the "
            "online session mirrors; `bench.match_speed --all-runs`):\n"
        )
        lines.append("| map | steps/s wall | steps/s CPU | correct edge | decisions P / R | p95 m |")
        lines.append("|---|---|---|---|---|---|")
        for name in MAPS:
            x = r["match"].get(name, {})
            o = x.get("offline_all_runs") if "error" not in x else None
            if o:
                lines.append(
                    f"| {name} | {_f(o['steps_per_s_wall'])} | {_f(o['steps_per_s_cpu'])} "
                    f"| {_f(o['edge_correct'], 1, 100)} % | {_f(o['precision'], 1, 100)} / "
                    f"{_f(o['recall'], 1, 100)} % | {_f(o['error_p95_m'], 1)} |"
                )
    c = r.get("cold_start", {})
    if c and "error" not in c:
        lines.append(
            f"\nJIT compile (first `navpdr match` on {c['walk']} with an empty numba cache): "
            f"{c['cold_cache']['cpu_s']:.1f} s CPU ({c['cold_cache']['wall_s']:.1f} s wall) vs "
            f"{c['warm_cache']['cpu_s']:.1f} s with the cache filled: **{c['compile_cpu_s']:.1f} s of compiling**, "
            f"once per machine and code version (`--online`, cache filled: {c['warm_cache_online']['cpu_s']:.1f} s).\n"
        )
    elif c:
        lines.append(f"\nJIT cold start: failed: {c['error']}\n")
    lines.append("## Online matcher (MatchSession, lag 3 steps, fed one step at a time)\n")
    lines.append(
        "| map | steps | agreement with offline | … always all runs | street agreement (all runs) "
        "| where offline sure (share) | offline kept run 1 (share) "
        "| correct edge | P / R | latency p50 / p99 / max ms wall | CPU |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in MAPS:
        x = r["match"].get(name, {})
        if "error" in x or not x:
            continue
        o = x["online"]
        lw, lc = o["latency_wall_ms"], o["latency_cpu_ms"]
        lines.append(
            f"| {name} | {x['steps']:,} | {_f(o['agreement_with_offline'], 2, 100)} % "
            f"| {_f(o.get('agreement_with_offline_all_runs'), 2, 100)} % "
            f"| {_f(o.get('street_agreement_with_offline'), 2, 100)} % "
            f"({_f(o.get('street_agreement_with_offline_all_runs'), 2, 100)} %) "
            f"| {_f(o.get('agreement_where_offline_sure'), 2, 100)} % ({_f(o.get('offline_sure_share'), 1, 100)} %) "
            f"| {_f(o.get('agreement_same_run'), 2, 100)} % ({_f(o.get('same_run_share'), 1, 100)} %) "
            f"| {_f(o['edge_correct'], 1, 100)} % "
            f"| {_f(o['precision'], 1, 100)} / {_f(o['recall'], 1, 100)} % | {lw['p50']:.2f} / {lw['p99']:.2f} / "
            f"{lw['max']:.1f} | {lc['p50']:.2f} / {lc['p99']:.2f} / {lc['max']:.1f} |"
        )
    lines.append("\n## Peers on identical input (the GNSS-free PDR track as lat/lon, same maps)\n")
    lines.append(
        "| map | matcher | walks | steps | steps/s wall | steps/s CPU | navpdr speed-up (CPU) | correct edge "
        "| failures |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for name in MAPS:
        x = r["match"].get(name, {})
        sub = x.get("peer_subset") if x and "error" not in x else None
        if sub:
            lines.append(
                f"| {name} | navpdr | {sub['walks']} | {sub['steps']:,} | {_f(sub['steps_per_s_wall'])} "
                f"| {_f(sub['steps_per_s_cpu'])} | 1× | {_f(sub['edge_correct'], 1, 100)} % | 0 |"
            )
        for peer in PEERS:
            y = r["peers"].get(f"{peer}/{name}", {})
            if not y or "error" in y:
                lines.append(f"| {name} | {peer} | failed: {y.get('error', 'not run')} |" + " |" * 6)
                continue
            up = (
                sub["steps_per_s_cpu"] / y["steps_per_s_cpu"]
                if sub and sub.get("steps_per_s_cpu") and y.get("steps_per_s_cpu") and not _all_failed(y)
                else None
            )
            fails = "; ".join(f"{f['walk']}: {f['error']}" for f in y["failures"]) or "0"
            lines.append(
                f"| {name} | {peer} {y['version']} | {y['walks']} | {y['steps']:,} | {_f(y['steps_per_s_wall'])} "
                f"| {_f(y['steps_per_s_cpu'])} | {_f(up, 1)}× | {_f(y['edge_correct'], 1, 100)} % | {fails} |"
            )
    lines.extend(_whole_hour_lines(r.get("whole_hour", {})))
    lines.extend(_scenario_lines(r.get("scenarios", {})))
    for issue in ("22", "8"):
        lines.append(f"\n## Targets (issue {issue})\n")
        for t in r["targets"]:
            if t.get("issue", "8") == issue:
                lines.append(f"- {'PASS' if t['ok'] else 'FAIL'}: {t['what']} — {t['value']}")
    return "\n".join(lines) + "\n"


def _whole_hour_lines(w: dict[str, Any]) -> list[str]:
    """The report's lines for the whole ``navpdr match --json`` process on the 1-hour walk."""
    if not w:
        return []
    if "error" in w:
        return [f"\n## Whole process, 1-hour walk\n\nfailed: {w['error']}"]
    return [
        "\n## Whole process, 1-hour walk (`navpdr match WALK --map maps/kusatsu.graphml --json`, fresh process)\n",
        f"{w['walk']} ({w['minutes']:.1f} min, GNSS lost after 60 s): {w['steps']:,} steps, {w['runs']} runs; "
        f"{w['wall_s']:.2f} s wall, {w['cpu_s']:.2f} s CPU → **{w['steps'] / w['cpu_s']:,.0f} steps/s CPU** "
        f"({w['steps'] / w['wall_s']:,.0f} wall); peak RSS {w['peak_rss_mib']:.0f} MiB "
        f"(`python -m bench.match_memory --minutes 60`).",
    ]


def _scenario_lines(s: dict[str, Any]) -> list[str]:
    """The report's lines for the unit scenarios over filter seeds (``bench.seed_robustness``)."""
    if not s:
        return []
    if "error" in s:
        return [f"\n## Unit scenarios over filter seeds\n\nfailed: {s['error']}"]
    out = [f"\n## Unit scenarios over filter seeds 0–{s['seeds'] - 1} (`python -m bench.seed_robustness`)\n"]
    out += ["| scenario | seeds passed | failing seeds | median p95 m | median scale |", "|---|---|---|---|---|"]
    for name, x in s["scenarios"].items():
        fail = ", ".join(map(str, x["failed_seeds"])) or "—"
        out.append(
            f"| {name} | {x['passed']} / {s['seeds']} | {fail} | {x['median_p95_m']:.2f} | {x['median_scale']:.3f} |"
        )
    return out


def targets(r: dict[str, Any]) -> list[dict[str, Any]]:
    """The done-when targets with this run's figures (CPU-time figures: what one core delivers)."""
    out: list[dict[str, Any]] = []

    def add(what: str, ok: bool, value: str) -> None:
        out.append({"what": what, "ok": bool(ok), "value": value})

    p = r["pdr"]
    if "error" not in p:
        add("PDR >= 1 M sensor samples/s on one core", p["samples_per_s_wall"] >= 1e6,
            f"{p['samples_per_s_wall'] / 1e6:.2f} M/s wall, {p['samples_per_s_cpu'] / 1e6:.2f} M/s CPU")  # fmt: skip
    ms = [x for x in r["match"].values() if "error" not in x]
    if ms:
        steps = sum(x["steps"] for x in ms)
        cpu = sum(x["offline"]["cpu_s"] for x in ms)
        wall = sum(x["offline"]["wall_s"] for x in ms)
        add("offline matching >= 5 k steps/s on one core", steps / cpu >= 5000,
            f"{steps / wall:,.0f} steps/s wall, {steps / cpu:,.0f} steps/s CPU over {steps:,} steps")  # fmt: skip
        agree = sum(x["online"]["agreement_with_offline"] * x["steps"] for x in ms) / steps
        value = f"{100 * agree:.2f} % of {steps:,} (edge, vs match_track)"
        if all(x["online"].get("agreement_with_offline_all_runs") is not None for x in ms):
            a_all = sum(x["online"]["agreement_with_offline_all_runs"] * x["steps"] for x in ms) / steps
            st = sum(x["online"]["street_agreement_with_offline_all_runs"] * x["steps"] for x in ms) / steps
            value += f"; {100 * a_all:.2f} % vs offline always running all runs (street: {100 * st:.2f} %)"
        add("online result agrees with offline on >= 98 % of steps", agree >= 0.98, value)
        p99c = max(x["online"]["latency_cpu_ms"]["p99"] for x in ms)
        p99w = max(x["online"]["latency_wall_ms"]["p99"] for x in ms)
        add("online update p99 <= 2 ms per step", p99c <= 2.0, f"worst map p99 {p99c:.2f} ms CPU, {p99w:.2f} ms wall")
        for peer in PEERS:
            ok_all, parts = True, []
            for name in MAPS:
                x, y = r["match"].get(name, {}), r["peers"].get(f"{peer}/{name}", {})
                sub = x.get("peer_subset") if "error" not in x else None
                if not sub or not y or "error" in y or not y.get("steps_per_s_cpu") or _all_failed(y):
                    ok_all = False
                    parts.append(f"{name}: no figure" + (" (every walk failed)" if y and _all_failed(y) else ""))
                    continue
                up = sub["steps_per_s_cpu"] / y["steps_per_s_cpu"]
                better = sub["edge_correct"] > y["edge_correct"]
                ok_all &= up >= 10 and better
                parts.append(
                    f"{name} {up:.1f}× faster, edge {100 * sub['edge_correct']:.1f} vs {100 * y['edge_correct']:.1f} %"
                )
            add(f"navpdr >= 10x faster than {peer} and more accurate", ok_all, "; ".join(parts))
    h = r.get("match_hour", {})
    if h and "error" not in h:
        peak = max(h["rss_peak_mib"], h.get("true_steps_track", {}).get("rss_peak_mib", 0.0))
        add(
            "a 1-hour walk matched within 1 GiB", peak <= 1024, f"peak RSS {peak:.0f} MiB (process, incl. walk and map)"
        )
    for t in out:
        t["issue"] = "8"
    return out + targets_issue22(r)


def _peer_ratio(r: dict[str, Any], peer: str) -> tuple[bool, str]:
    """Whether navpdr is >= 4x the peer's CPU speed on every map at no loss of correct-edge share; the figures."""
    ok_all, parts = True, []
    for name in MAPS:
        x, y = r["match"].get(name, {}), r["peers"].get(f"{peer}/{name}", {})
        sub = x.get("peer_subset") if "error" not in x else None
        if not sub or not y or "error" in y or not y.get("steps_per_s_cpu") or _all_failed(y):
            why = ("every walk failed" if _all_failed(y) else y.get("error", "no figure")) if y else "not run"
            return False, f"{name}: {why}"
        up = sub["steps_per_s_cpu"] / y["steps_per_s_cpu"]
        ok_all &= up >= 4 and sub["edge_correct"] >= y["edge_correct"]
        parts.append(f"{name} {up:.1f}×, edge {100 * sub['edge_correct']:.1f} vs {100 * y['edge_correct']:.1f} %")
    return ok_all, "; ".join(parts)


def _all_failed(y: dict[str, Any]) -> bool:
    """Whether a peer failed on every walk it was given (its speed then measures its time-outs, not matching)."""
    return bool(y.get("walks")) and len(y.get("failures", [])) >= int(y["walks"])


def targets_issue22(r: dict[str, Any]) -> list[dict[str, Any]]:
    """Issue 22's targets, side by side, with this run's figures (CPU time: what one core delivers)."""
    out: list[dict[str, Any]] = []

    def add(what: str, ok: bool, value: str) -> None:
        out.append({"what": what, "ok": bool(ok), "value": value, "issue": "22"})

    ms = [x for x in r["match"].values() if "error" not in x]
    if ms:
        steps = sum(x["steps"] for x in ms)
        cpu = sum(x["offline"]["cpu_s"] for x in ms)
        add("offline matching >= 20 k steps/s per core", steps / cpu >= 20000,
            f"{steps / cpu:,.0f} steps/s CPU over {steps:,} steps (default runs)")  # fmt: skip
        p99c = max(x["online"]["latency_cpu_ms"]["p99"] for x in ms)
        add("online p99 <= 1 ms per step", p99c <= 1.0, f"worst map p99 {p99c:.2f} ms CPU")
    w = r.get("whole_hour", {})
    if w and "error" not in w:
        sps = w["steps"] / w["cpu_s"]
        add("whole process on the 1-hour walk >= 5 k steps/s", sps >= 5000,
            f"{sps:,.0f} steps/s CPU, {w['steps'] / w['wall_s']:,.0f} wall ({w['steps']:,} steps)")  # fmt: skip
        add("a 1-hour walk matches in <= 500 MB peak RSS, whole process", w["peak_rss_mib"] * 2**20 <= 500e6,
            f"{w['peak_rss_mib']:.0f} MiB")  # fmt: skip
    if ms:
        ok, value = _peer_ratio(r, "mappymatch")
        add(">= 4x mappymatch's speed at no loss of accuracy (correct edge, same tracks)", ok, value)
    s = r.get("scenarios", {})
    if s and "error" not in s:
        names = ("straight_walk", "u_turn_mid_street", "u_turn_at_an_intersection")
        got = {n: s["scenarios"][n]["passed"] for n in names}
        add("straight-walk and u-turn scenarios on 10 of 10 filter seeds", all(v == s["seeds"] for v in got.values()),
            ", ".join(f"{n} {v}/{s['seeds']}" for n, v in got.items()))  # fmt: skip
    return out


def measure_whole_hour() -> dict[str, Any]:
    """``navpdr match --json`` of ``bench.match_memory``'s 60-minute walk as a fresh process on one core."""
    from bench import match_memory

    try:
        res = match_memory.measure("kusatsu", [60])
    except (SystemExit, OSError, subprocess.CalledProcessError) as e:
        return {"error": str(e)}
    row = res["walks"][0]
    walk = match_memory.walk_file("kusatsu", 60)
    return {"walk": str(walk.relative_to(ROOT)), **row}


def measure_scenarios(seeds: int = 10) -> dict[str, Any]:
    """The unit scenarios over filter seeds 0..seeds-1 with the default config (``bench.seed_robustness``)."""
    from bench import seed_robustness
    from navpdr.matching import MatchConfig

    res = seed_robustness.run({"default": MatchConfig()}, list(range(seeds)))["default"]
    return {"seeds": seeds, **res}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 walks per map, peers on 1 walk per map")
    ap.add_argument("--walks", type=int, default=None, help="walks per map (default 100; --quick 3)")
    ap.add_argument(
        "--peer-walks", type=int, default=None, help="walks per map given to the peers (default 5; quick 1)"
    )
    ap.add_argument("--no-peers", action="store_true", help="skip the peers")
    ap.add_argument("--report", type=Path, default=None, help="only print the report of a saved run_all JSON")
    a = ap.parse_args(argv)
    if a.report is not None:
        saved = json.loads(a.report.read_text())
        saved["targets"] = targets(saved)
        print(report(saved))
        return 0
    walks = a.walks or (3 if a.quick else 100)
    peer_walks = a.peer_walks or (1 if a.quick else 5)
    folder = OUT / ("evalset-quick" if a.quick else "evalset-flat")
    sha = ensure_evalset(folder, 3 if a.quick else None)
    t0 = time.time()
    r: dict[str, Any] = {
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "command": "python -m bench.run_all" + (" --quick" if a.quick else ""),
        "machine": machine(),
        "git": git_state(),
        "evalset": str(folder.relative_to(ROOT)),
        "evalset_sha256": sha,
        "walks_per_map": walks,
        "peer_walks_per_map": peer_walks,
        "match": {},
        "peers": {},
    }
    print("PDR throughput …", file=sys.stderr)
    r["pdr"] = run_child("bench.pdr_speed", ["--json"])
    print("JIT cold start …", file=sys.stderr)
    r["cold_start"] = run_child("bench.match_speed", ["--cold-start", "--evalset", str(folder), "--json"])
    print("1-hour walk matching …", file=sys.stderr)
    r["match_hour"] = run_child("bench.match_speed", ["--hour", "--json"])
    for name in MAPS:
        print(f"matching {name} …", file=sys.stderr)
        args = [
            "--map",
            name,
            "--walks",
            str(walks),
            "--peer-walks",
            str(peer_walks),
            "--evalset",
            str(folder),
            "--all-runs",
            "--json",
        ]
        r["match"][name] = run_child("bench.match_speed", args)
    print("whole process, 1-hour walk …", file=sys.stderr)
    r["whole_hour"] = measure_whole_hour()
    print("unit scenarios over filter seeds …", file=sys.stderr)
    r["scenarios"] = measure_scenarios()
    py = None if a.no_peers else peer_python()
    for peer in PEERS:
        for name in MAPS:
            key = f"{peer}/{name}"
            if a.no_peers:
                continue
            if py is None:
                r["peers"][key] = {"error": "peers not installed (see bench/README.md: bench/out/venv)"}
                continue
            print(f"peer {key} …", file=sys.stderr)
            inp = OUT / "tracks" / f"{name}.json"
            r["peers"][key] = run_child(
                "bench.peers", ["--peer", peer, "--input", str(inp), "--walks", str(peer_walks), "--json"], python=py
            )
    r["elapsed_s"] = round(time.time() - t0, 1)
    r["targets"] = targets(r)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / ("run_all-quick.json" if a.quick else "run_all.json")).write_text(json.dumps(r, indent=1, sort_keys=True))
    text = report(r)
    (OUT / ("run_all-quick.md" if a.quick else "run_all.md")).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

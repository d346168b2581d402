"""``navpdr warmup``: compile the matcher's kernels into numba's cache (run once after installing)."""

from __future__ import annotations

from navpdr.cli.app import app


@app.command("warmup")
def warmup_cmd() -> None:
    """Compile the matcher's numba kernels into numba's cache, so that no match pays the compiling (about
    30 s of CPU on a fresh install or after the matcher's code changed; seconds when the cache is full)."""
    from navpdr.matching.warmup import warm_up

    r = warm_up()
    where = ", ".join(r.cache_dirs) or "no cache (numba caching is off)"
    print(f"navpdr warmup: {r.kernels} kernels ready in {r.seconds:.1f} s; numba cache: {where}")

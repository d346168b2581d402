"""``navpdr warmup`` compiles every signature a match uses, and numba gets a cache folder even on a read-only
install (navpdr.matching.warmup, navpdr.matching._numba_cache)."""

from __future__ import annotations

import os
import tempfile

import pytest

from navpdr.matching import _numba_cache
from navpdr.matching.warmup import dispatchers, warm_up
from tests.matching.nets import grid_network, node, walk_path


def _signatures() -> dict[str, set[str]]:
    return {name: {str(s) for s in d.signatures} for name, d in dispatchers().items()}


def test_warm_up_compiles_every_signature_a_match_uses(capsys: pytest.CaptureFixture[str]) -> None:
    from navpdr.cli import run
    from navpdr.matching import MatchConfig, match_track
    from navpdr.matching.online import match_track_online

    assert run(["warmup"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("navpdr warmup: ") and "kernels ready" in out
    report = warm_up()
    assert report.kernels == len(dispatchers()) >= 40 and report.signatures >= 10
    before = _signatures()
    net = grid_network()
    tr = walk_path(net, [node(0, 0), node(3, 0), node(3, 2), node(1, 2)], bias_deg=5.0).track
    cfg = MatchConfig().updated(n_particles=200)
    match_track(tr, net, config=cfg)
    match_track_online(tr, net, config=cfg)
    assert _signatures() == before  # nothing left to compile after the warm-up


def test_a_read_only_install_caches_in_a_temporary_folder(monkeypatch: pytest.MonkeyPatch) -> None:
    from numba.core import caching, config

    monkeypatch.setattr(config, "CACHE_DIR", "")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    for locator in (caching.InTreeCacheLocator, caching.UserWideCacheLocator):  # nothing writable
        monkeypatch.setattr(locator, "from_function", classmethod(lambda cls, f, p: None))
    path = _numba_cache.ensure_cache_dir()
    assert path == os.path.join(tempfile.gettempdir(), f"navpdr-numba-{os.getuid()}")
    assert config.CACHE_DIR == path and os.environ["NUMBA_CACHE_DIR"] == path
    assert _numba_cache.ensure_cache_dir() is None  # a cache folder set (by the user or above) stands


def test_numbas_own_cache_folder_stands_when_writable(monkeypatch: pytest.MonkeyPatch) -> None:
    from numba.core import config

    monkeypatch.setattr(config, "CACHE_DIR", "")
    assert _numba_cache.ensure_cache_dir() is None  # this checkout's __pycache__ is writable
    assert config.CACHE_DIR == ""

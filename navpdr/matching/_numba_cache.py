"""Where numba caches the matcher's compiled kernels: numba's own choice, or a temporary folder when it has
none (a read-only install without a writable home), instead of failing at import.

numba looks, in order, at ``NUMBA_CACHE_DIR``, ``__pycache__`` beside the kernels' source and the user's cache
folder (``~/.cache/numba``); when none is writable, ``njit(cache=True)`` raises at import. :func:`ensure_cache_dir`
then points numba (and child processes, through the environment) at ``<tempdir>/navpdr-numba-<uid>``.
"""

from __future__ import annotations

import os
import tempfile


def ensure_cache_dir() -> str | None:
    """Give numba a writable cache folder when it has none; return it (None: numba's own choice stands)."""
    from typing import Any

    from numba.core import caching, config

    if getattr(config, "CACHE_DIR", ""):
        return None
    source = os.path.join(os.path.dirname(os.path.abspath(__file__)), "_kernels.py")

    def probe() -> None:  # the locators only read a function's first line number
        return None

    locators: tuple[Any, ...] = (caching.InTreeCacheLocator, caching.UserWideCacheLocator)
    for locator in locators:
        if locator.from_function(probe, source) is not None:
            return None
    uid = getattr(os, "getuid", lambda: 0)()
    path = os.path.join(tempfile.gettempdir(), f"navpdr-numba-{uid}")
    setattr(config, "CACHE_DIR", path)  # noqa: B010 (numba's config module declares no attributes)
    os.environ.setdefault("NUMBA_CACHE_DIR", path)
    return path

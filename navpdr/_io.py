"""Small file helpers shared by every reader and writer.

* :func:`require_file` checks an input before it is opened (missing, empty, a folder, unreadable);
* :func:`check_outputs` checks every output of a command before the work starts (a folder, a missing or
  read-only folder, two outputs on one file, an output that would overwrite an input);
* :func:`atomic_write` / :func:`atomic_path` write through a temporary file next to the target, so a failure
  never leaves a half-written file; files get the permissions the umask allows, like any other program's;
* :func:`output_transaction` makes several outputs land together or not at all: inside it, every atomic
  write keeps its temporary file until the block ends without error, and then all are moved into place.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import math
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from navpdr.errors import ConfigError, InputError

#: Temporary files waiting for the end of the current :func:`output_transaction` (None: no transaction).
_PENDING: contextvars.ContextVar[list[tuple[str, Path]] | None] = contextvars.ContextVar("navpdr_pending", default=None)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _check_target(target: Path) -> None:
    if target.is_dir():
        raise InputError(f"cannot write {target}: it is a folder; give a file name inside it")
    parent = target.parent
    if not parent.exists():
        raise InputError(f"cannot write {target}: folder {parent} does not exist; create it first")
    if not parent.is_dir():
        raise InputError(f"cannot write {target}: {parent} is a file, not a folder")
    if target.exists() and not target.is_file():
        raise InputError(f"cannot write {target}: it exists and is not a regular file")


def _mkstemp(target: Path) -> tuple[int, str]:
    _check_target(target)
    try:
        return tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    except OSError as exc:
        raise InputError(
            f"cannot write {target}: folder {target.parent} is not writable ({_reason(exc)}); "
            "choose another output folder"
        ) from None


def _finish(tmp: str, target: Path) -> None:
    """Move ``tmp`` onto ``target`` now, or at the end of the current transaction."""
    pending = _PENDING.get()
    if pending is not None:
        pending.append((tmp, target))
        return
    _replace(tmp, target)


def _replace(tmp: str, target: Path) -> None:
    try:
        os.replace(tmp, target)
    except OSError as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise InputError(f"cannot write {target}: {_reason(exc)}") from None


@contextlib.contextmanager
def atomic_write(path: str | os.PathLike[str], mode: str = "w", encoding: str | None = "utf-8") -> Iterator[IO]:  # type: ignore[type-arg]
    """Open a temporary file next to ``path`` and move it into place only if the block succeeds.

    Raises :class:`InputError` when ``path`` is a folder or its folder is missing or not writable."""
    target = Path(path)
    fd, tmp = _mkstemp(target)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, mode, encoding=None if "b" in mode else encoding) as fh:
            yield fh
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _finish(tmp, target)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[str]:
    """A temporary file name next to ``path`` for writers that want a name (not a handle); moved into place
    (with the umask's permissions) only if the block succeeds."""
    target = Path(path)
    fd, tmp = _mkstemp(target)
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _finish(tmp, target)


@contextlib.contextmanager
def output_transaction() -> Iterator[None]:
    """Every :func:`atomic_write` inside the block lands when the block ends without error, or none does.

    Nested transactions join the outermost one."""
    if _PENDING.get() is not None:
        yield
        return
    pending: list[tuple[str, Path]] = []
    token = _PENDING.set(pending)
    try:
        yield
    except BaseException:
        for tmp, _target in pending:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        raise
    finally:
        _PENDING.reset(token)
    for i, (tmp, target) in enumerate(pending):
        try:
            _replace(tmp, target)
        except InputError:
            for rest, _t in pending[i + 1 :]:
                with contextlib.suppress(OSError):
                    os.unlink(rest)
            raise


def check_outputs(
    *outputs: tuple[str, str | os.PathLike[str] | None],
    inputs: tuple[str | os.PathLike[str] | None, ...] = (),
) -> None:
    """Refuse, before any work, outputs that cannot be written: each ``(option, path)`` (None = not asked for).

    An output must not be a folder, its folder must exist and be writable (tried with a temporary file), no
    two outputs may be one file, and no output may be one of ``inputs``. :class:`InputError` or
    :class:`ConfigError`, naming the option."""
    seen: dict[Path, str] = {}
    ins = {Path(p).resolve() for p in inputs if p is not None}
    for option, raw in outputs:
        if raw is None:
            continue
        target = Path(raw)
        if not str(raw).strip():
            raise ConfigError(f"{option} wants a file name, got an empty string")
        try:
            fd, tmp = _mkstemp(target)
        except InputError as exc:
            raise InputError(f"{option}: {exc}") from None
        os.close(fd)
        os.unlink(tmp)
        key = target.resolve()
        if key in seen:
            raise ConfigError(f"{seen[key]} and {option} name the same file {target}; give two different files")
        if key in ins:
            raise ConfigError(f"{option} {target} would overwrite an input of the command; give another file")
        seen[key] = option


def require_file(
    path: str | os.PathLike[str],
    what: str = "file",
    error: type[InputError] = InputError,
    *,
    allow_dir: bool = False,
) -> Path:
    """Return ``path`` as a Path, raising ``error`` (an :class:`InputError`) when it does not exist, is empty,
    is a folder (unless ``allow_dir``) or cannot be read."""
    p = Path(path)
    if not str(path).strip():
        raise error(f"{what}: an empty file name was given")
    try:
        if not p.exists():
            raise error(f"{what} not found: {p}")
        if p.is_dir():
            if allow_dir:
                return p
            raise error(f"{what} {p} is a folder, not a file; give the file inside it")
        if not p.is_file():
            raise error(f"{what} {p} is not a regular file (a device or a pipe); give a file")
        if p.stat().st_size == 0:
            raise error(f"{what} is empty: {p}")
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        if exc.errno == errno.ENAMETOOLONG:
            raise error(f"{what}: the file name is too long") from None
        raise error(f"cannot read {what} {p}: {_reason(exc)}") from None
    return p


def json_ready(v: Any) -> Any:
    """``v`` with nan/inf as None and numpy scalars as Python numbers, dict keys as strings: what every JSON
    output of navpdr (the CLI's ``--json``, the server's answers) prints."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {str(k): json_ready(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_ready(x) for x in v]
    if hasattr(v, "item") and callable(v.item):  # numpy scalar
        return json_ready(v.item())
    return v

"""Atomic file writes: every result file of the project is written through :func:`atomic_open`.

The data go to a temporary file in the destination's directory (``.<name>.<random>.tmp``), which is
flushed and fsync'ed and then renamed onto the destination with ``os.replace`` (atomic on POSIX and
Windows within one file system); the directory is fsync'ed so that the rename survives a power cut. A
crash, a full disk or an exception midway leaves the previous file (or none), never a partial one, and the
temporary file is removed. Missing parent directories are created. A new file gets the permissions of a
plain ``open`` (``0o666`` less the umask); a replaced file keeps its own.

The wrappers cover what the project writes: bytes, text, JSON, numpy ``.npz`` archives, and anything a
library writes to a file object (``atomic_write(path, lambda f: fig.savefig(f, format="png"))``).
"""

from __future__ import annotations

import contextlib
import json
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "atomic_open",
    "atomic_write",
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_savez",
    "temporary_files",
]

_TMP_SUFFIX = ".tmp"


def _umask() -> int:
    mask = os.umask(0o022)  # the only portable way to read it: set and restore
    os.umask(mask)
    return mask


_NEW_FILE_MODE = 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "wb", **kwargs) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` (``mode`` "wb" or "w", ``kwargs`` as for :func:`open`); on a
    normal exit of the ``with`` block fsync it and ``os.replace`` it onto ``path``.

    On an exception the temporary file is removed, ``path`` is untouched and the exception propagates.
    """
    if mode not in ("w", "wb", "wt"):
        raise ValueError(f"atomic_open: mode {mode!r} must be 'w' or 'wb'")
    path = Path(path)
    d = path.parent
    d.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=_TMP_SUFFIX, dir=d)
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            os.chmod(tmp, _mode_for(path))
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(d)


def atomic_write(path: str | os.PathLike, write_fn: Callable[[IO[bytes]], Any], mode: str = "wb") -> Path:
    """Call ``write_fn(file)`` on the temporary file of :func:`atomic_open`; returns ``path``."""
    with atomic_open(path, mode) as f:
        write_fn(f)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    return atomic_write(path, lambda f: f.write(data))


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (``\\n`` line ends on every platform); returns ``path``."""
    return atomic_write_bytes(path, text.encode(encoding))


def atomic_write_json(path: str | os.PathLike, obj: Any, **dumps_kwargs) -> Path:
    """Write ``json.dumps(obj, **dumps_kwargs)`` and a final newline to ``path`` atomically (nothing is
    written when ``obj`` cannot be serialised); returns ``path``."""
    return atomic_write_text(path, json.dumps(obj, **dumps_kwargs) + "\n")


def atomic_savez(path: str | os.PathLike, **arrays) -> Path:
    """``numpy.savez(path, **arrays)`` atomically (``path`` is used as given: no ``.npz`` is appended);
    returns ``path``."""
    return atomic_write(path, lambda f: np.savez(f, **arrays))


def temporary_files(directory: str | os.PathLike, name: str = "*") -> list[Path]:
    """The temporary files that writes to ``directory/name`` (a glob) left behind when their process was
    killed between creating and renaming them (for clean-up by the one writer of that directory)."""
    return sorted(Path(directory).glob(f".{name}.*{_TMP_SUFFIX}"))


def _mode_for(path: Path) -> int:
    """The permission bits of ``path`` if it exists, else those ``open`` gives a new file."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except FileNotFoundError:
        return _NEW_FILE_MODE


def _fsync_dir(d: Path) -> None:
    """Make the rename durable (POSIX); skipped where a directory cannot be opened (Windows)."""
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)

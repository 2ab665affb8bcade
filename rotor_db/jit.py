"""The project's one numba configuration: every jitted kernel uses :func:`njit` from here.

``cache=True`` everywhere (on-disk cache: a kernel compiles once per machine, not in every process);
``fastmath`` is off so NaN and infinity checks in kernels stay valid; ``error_model="numpy"`` so a
division by zero gives inf/NaN that the kernel turns into a status code instead of raising inside
compiled code.

Cache invalidation. Numba keys a cached kernel on its own source file only: a kernel that calls a jitted
function of another module keeps running the old callee after that module changes. So the cache lives in
a directory named by a fingerprint of every module that holds jitted code (their sizes and contents):
any change to any kernel source starts a fresh cache. The base directory is ``$NUMBA_CACHE_DIR`` when set,
else ``~/.cache/helisim/numba`` (``$XDG_CACHE_HOME`` respected); an unwritable base falls back to numba's
default location next to the sources.

It lives in ``rotor_db`` because the dependency direction is ``tools -> sim -> rotor_db``: both the
simulator and the database library import it from here.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba

__all__ = ["njit", "NUMBA_OPTIONS", "cache_dir"]

NUMBA_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True, "_nrt": True}

_ROOT = Path(__file__).resolve().parent.parent
_JIT_TREES = ("rotor_db", "sim/core", "sim/rotor")


def _fingerprint() -> str:
    h = hashlib.sha256()
    for tree in _JIT_TREES:
        d = _ROOT / tree
        if not d.is_dir():
            continue
        for p in sorted(d.rglob("*.py")):
            try:
                h.update(str(p.relative_to(_ROOT)).encode())
                h.update(p.read_bytes())
            except OSError:
                continue
    return h.hexdigest()[:16]


def _choose_cache_dir() -> str | None:
    base = os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        base = os.path.join(xdg, "helisim", "numba")
    path = os.path.join(base, _fingerprint())
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, ".write-test")
        with open(probe, "w") as fh:
            fh.write("ok")
        os.remove(probe)
    except OSError:
        return None
    return path


_CACHE_DIR = _choose_cache_dir()
if _CACHE_DIR is not None:
    # read by numba when each cached dispatcher is created, i.e. at decoration time below
    numba.config.CACHE_DIR = _CACHE_DIR


def cache_dir() -> str | None:
    """The on-disk kernel cache directory in use (None: numba's default next to the sources)."""
    return _CACHE_DIR


def njit(*args, **kwargs):
    """``numba.njit`` with the project defaults (usable bare or with extra options)."""
    opts = dict(NUMBA_OPTIONS)
    opts.update(kwargs)
    if args and callable(args[0]) and len(args) == 1 and not kwargs:
        return numba.njit(**opts)(args[0])
    return numba.njit(*args, **opts)

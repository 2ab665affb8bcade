"""The project's one numba configuration: every jitted kernel uses :func:`njit` from here.

``cache=True`` everywhere (on-disk cache, see DESIGN.md "Numba rules"); ``fastmath`` is off so NaN and
infinity checks in kernels stay valid; ``error_model="numpy"`` so a division by zero gives inf/NaN that
the kernel turns into a status code instead of raising inside compiled code.

It lives in ``rotor_db`` because the dependency direction is ``tools -> sim -> rotor_db``: both the
simulator and the database library import it from here.
"""

from __future__ import annotations

import numba

__all__ = ["njit", "NUMBA_OPTIONS"]

NUMBA_OPTIONS = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}


def njit(*args, **kwargs):
    """``numba.njit`` with the project defaults (usable bare or with extra options)."""
    opts = dict(NUMBA_OPTIONS)
    opts.update(kwargs)
    if args and callable(args[0]) and len(args) == 1 and not kwargs:
        return numba.njit(**opts)(args[0])
    return numba.njit(*args, **opts)

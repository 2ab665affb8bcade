"""Stop conditions as data over the record row: the one stop check of a flight.

A scenario's ``[stop]`` table (``sim.scenario.StopConditions``) becomes a :class:`StopTable`
(``StopConditions.limits``); the compiled flight kernel (``sim.core.flight``) evaluates
:func:`first_crossed` on the record row of every frame, and the loop names the limit crossed with
``sim.scenario.stop_message``. :func:`first_crossed` is plain Python that numba compiles as it is: the
kernel compiles this very function, Python callers use it uncompiled.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["StopTable", "STOP_TIME_TOLERANCE_S", "first_crossed"]

STOP_TIME_TOLERANCE_S = 1e-9
"""[s] A frame ending within this of the stop time ends the run (frame times are multiples of dt)."""


class StopTable(NamedTuple):
    """Stop conditions over the record row: the run stops after the first frame whose row has, for a limit
    ``i``, ``v < lower[i]`` or ``v > upper[i]`` with ``v = row[channel[i]]`` (``|v|`` where ``use_abs[i]``),
    or ``row[time_channel] >= time - STOP_TIME_TOLERANCE_S`` (:func:`first_crossed`, in this order). SI
    units, as the record row."""

    channel: np.ndarray  # (n,) int64: index in the record row
    lower: np.ndarray  # (n,) float64 [SI]: -inf for none
    upper: np.ndarray  # (n,) float64 [SI]: +inf for none
    use_abs: np.ndarray  # (n,) bool: compare |value|
    time_channel: int  # index of t in the record row
    time: float  # [s]: inf for none


def first_crossed(lim: StopTable, row) -> int:
    """Index of the first limit of ``lim`` the record ``row`` crosses, ``len(lim.channel)`` for the stop
    time, -1 for none (a NaN crosses nothing: divergence is the frame's own check)."""
    n = lim.channel.shape[0]
    for i in range(n):
        v = row[lim.channel[i]]
        if lim.use_abs[i]:
            v = abs(v)
        if v < lim.lower[i] or v > lim.upper[i]:
            return i
    if row[lim.time_channel] >= lim.time - STOP_TIME_TOLERANCE_S:
        return n
    return -1

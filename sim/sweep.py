"""Sweeps of trims over speed, each warm-started from the previous solution (``helisim trim-sweep``,
``helisim linearize --speeds-kn``, the pilot-gain design of :mod:`sim.gains`)."""

from __future__ import annotations

import math

import numpy as np

from sim.core import state as S
from sim.trim import FlightCondition, TrimFailure, trim_vehicle

__all__ = ["trim_unknowns", "trim_sweep", "parse_speeds"]


def trim_unknowns(trim) -> np.ndarray:
    """The unknown vector of :func:`sim.trim.trim_vehicle` (its ``x0``) of a solved trim (a warm start)."""
    return np.array([*trim.controls[:4], trim.phi, trim.theta, trim.psi - trim.condition.heading,
                     trim.state[S.I_LAM_TR]], dtype=float)


def trim_sweep(cfg, rotor, speeds_kn, *, climb_fpm: float = 0.0, altitude_m: float = 0.0, on_point=None):
    """Trim at every speed [kn], warm-started from the previous solution (its unknowns and the rotor's
    periodic state, which makes a sweep with the full rotor affordable). A speed that does not trim gives
    ``converged: false`` with the error, and the sweep goes on from the last good solution. Returns a list
    of ``(VehicleTrim or None, user dict)``; ``on_point(d)`` is called after each speed (progress)."""
    out = []
    x0 = None
    rs = None
    for v in speeds_kn:
        cond = FlightCondition.from_user(speed_kn=v, climb_fpm=climb_fpm, altitude_m=altitude_m)
        if rs is not None and hasattr(rotor, "set_state"):
            rotor.set_state(rs)
        try:
            tr = trim_vehicle(cfg, rotor, cond, x0=x0)
            d = tr.as_user_dict()
            x0, rs = trim_unknowns(tr), tr.rotor_state
        except TrimFailure as e:
            tr = getattr(e, "result", None)
            d = tr.as_user_dict() if tr is not None else {"speed_kn": v, "converged": False}
            d["error"] = str(e)
            d["converged"] = False
            tr = None
        out.append((tr, d))
        if on_point is not None:
            on_point(d)
    return out


def parse_speeds(text: str) -> list[float]:
    """``"0:140:10"`` (start:stop:step, stop included) or ``"0,40,80"`` -> speeds [kn] (the
    ``--speeds-kn`` of the sweeps)."""
    try:
        if ":" in text:
            parts = [float(p) for p in text.split(":")]
            if len(parts) != 3:
                raise ValueError
            a, b, s = parts
            if s <= 0 or b < a:
                raise ValueError
            n = int(math.floor((b - a) / s + 1e-9))
            out = [a + i * s for i in range(n + 1)]
        else:
            out = [float(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ValueError(f"--speeds-kn {text!r}: expected START:STOP:STEP (STEP > 0, STOP >= START) "
                         "or a comma-separated list of speeds in knots") from None
    if not out or any(not math.isfinite(v) or v < 0 for v in out):
        raise ValueError(f"--speeds-kn {text!r}: speeds must be finite and >= 0 kn")
    return out

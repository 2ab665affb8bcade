"""Pilot inceptors -> blade pitches: linear mapping through the control ranges, limits and rate limits.

Inceptor vector (normalised, the order of the frame schema)::

    0 stick_lat   lateral cyclic stick   -1 full left .. +1 full right
    1 stick_lon   longitudinal stick     -1 full aft  .. +1 full forward
    2 collective  collective lever        0 full down .. 1 full up
    3 pedal       pedals                 -1 full left .. +1 full right

Pitch vector [rad]: ``theta0`` (main-rotor collective at r = 0), ``theta1s`` (longitudinal cyclic),
``theta1c`` (lateral cyclic), ``theta0_tail`` (tail-rotor collective). The mapping is linear from end
stop to end stop (Padfield's conventions, see ``sim/conventions.py``):

- collective 0 -> theta0 low, 1 -> high;
- stick forward (+1) -> theta1s low (negative theta1s tilts the disc forward, nose down), aft (-1) -> high;
- stick right (+1) -> theta1c low: with the anticlockwise rotor the flapping lags the pitch by about
  90 deg, so ``beta1s ~ theta1c`` and negative theta1c tilts the disc to starboard (roll right);
- right pedal (+1) -> theta0_tail low: less tail-rotor thrust to starboard, so the main-rotor torque
  reaction yaws the nose right (positive yaw rate).

The actuators move each pitch towards its commanded value at most ``rate * dt`` per step and keep it
inside the range.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = ["ControlParams", "N_CONTROLS", "inceptors_to_pitch", "pitch_to_inceptors", "actuator_step",
           "STATUS_OK", "STATUS_CLIPPED", "STATUS_NAN"]

N_CONTROLS = 4
STATUS_OK = 0
STATUS_CLIPPED = 1
"""An inceptor was outside its range and was clipped."""
STATUS_NAN = 2
"""An inceptor was not finite: the pitches were held."""


class ControlParams(NamedTuple):
    """Control ranges and rate limits, order (theta0, theta1s, theta1c, theta0_tail)."""

    lo: np.ndarray
    """(4,) lower pitch limits [rad]."""
    hi: np.ndarray
    """(4,) upper pitch limits [rad]."""
    rate: np.ndarray
    """(4,) pitch rate limits [rad/s]."""


@njit
def _clip_inceptors(inc):
    """Clipped inceptors (tuple) and a status."""
    st = STATUS_OK
    vals = (inc[0], inc[1], inc[2], inc[3])
    for v in vals:
        if not np.isfinite(v):
            return 0.0, 0.0, 0.0, 0.0, STATUS_NAN
    a = min(1.0, max(-1.0, vals[0]))
    b = min(1.0, max(-1.0, vals[1]))
    c = min(1.0, max(0.0, vals[2]))
    d = min(1.0, max(-1.0, vals[3]))
    if a != vals[0] or b != vals[1] or c != vals[2] or d != vals[3]:
        st = STATUS_CLIPPED
    return a, b, c, d, st


@njit
def inceptors_to_pitch(inc, cp, out):
    """Commanded pitches (no rate limit) for inceptors ``inc`` (4,); writes ``out`` (4,); returns a status."""
    a, b, c, d, st = _clip_inceptors(inc)
    if st == STATUS_NAN:
        return st
    lo, hi = cp.lo, cp.hi
    out[0] = lo[0] + c * (hi[0] - lo[0])
    out[1] = lo[1] + 0.5 * (1.0 - b) * (hi[1] - lo[1])
    out[2] = lo[2] + 0.5 * (1.0 - a) * (hi[2] - lo[2])
    out[3] = lo[3] + 0.5 * (1.0 - d) * (hi[3] - lo[3])
    return st


@njit
def pitch_to_inceptors(pitch, cp, out):
    """Inverse mapping: the inceptor positions (4,) that command ``pitch`` (4,) (not clipped)."""
    lo, hi = cp.lo, cp.hi
    out[2] = (pitch[0] - lo[0]) / (hi[0] - lo[0])
    out[1] = 1.0 - 2.0 * (pitch[1] - lo[1]) / (hi[1] - lo[1])
    out[0] = 1.0 - 2.0 * (pitch[2] - lo[2]) / (hi[2] - lo[2])
    out[3] = 1.0 - 2.0 * (pitch[3] - lo[3]) / (hi[3] - lo[3])


@njit
def actuator_step(inc, pitch, dt, cp, cmd):
    """Advance the actuator pitches ``pitch`` (4,) in place one step ``dt`` [s] towards the command of
    inceptors ``inc`` (4,), rate limited and kept inside the ranges; ``cmd`` (4,) receives the commanded
    pitches. Returns a status (0 ok, 1 inceptor clipped, 2 non-finite inceptor: pitches held)."""
    st = inceptors_to_pitch(inc, cp, cmd)
    if st == STATUS_NAN:
        for i in range(4):
            cmd[i] = pitch[i]
        return st
    for i in range(4):
        dmax = cp.rate[i] * dt
        d = min(dmax, max(-dmax, cmd[i] - pitch[i]))
        pitch[i] = min(cp.hi[i], max(cp.lo[i], pitch[i] + d))
    return st

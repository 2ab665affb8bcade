"""The control phase angle of a rotor: which cyclic pitch pitches the hub.

A cyclic pitch makes the blades flap with a phase lag behind it: 90 deg for a teetering rotor with no
spring, less for a rotor whose flap frequency is above 1/rev (hinge offset, hinge spring, hingeless hub)
and the less the lower its Lock number (Johnson, *Rotorcraft Aeromechanics*, 2013, sec. 18.2). The hub
moments follow the flapping, so ``theta1s`` alone then rolls the hub as well as pitching it. The control
phase angle ``delta`` is the direction of the cyclic ``(theta1s, theta1c) = k (cos delta, sin delta)`` that
gives a pure pitching moment: from the derivatives of the hub moments with respect to the cyclic pitches
at a trim, ``dL/dtheta1s cos delta + dL/dtheta1c sin delta = 0`` with a nose-down moment for ``k < 0``
(``k`` is then the forward "longitudinal" cyclic of a mixing that has this phase; ``sim.config`` mixing
tables). A clockwise rotor (the mirror image) has the same angle on its own azimuth.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.rotor.contract import HubMotion, RotorControls

__all__ = ["ControlPhase", "control_phase"]


class ControlPhase(NamedTuple):
    """``derivatives`` (2, 2) [N m/rad]: rows (L, M), columns (theta1s, theta1c); ``delta`` [rad] the
    control phase angle; ``pitch_moment`` [N m/rad] the hub pitching moment per rad of that cyclic (k = 1,
    nose up)."""

    derivatives: np.ndarray
    delta: float
    pitch_moment: float

    def as_dict(self) -> dict:
        d = self.derivatives
        return {"dL_dtheta1s_N_m_per_rad": float(d[0, 0]), "dL_dtheta1c_N_m_per_rad": float(d[0, 1]),
                "dM_dtheta1s_N_m_per_rad": float(d[1, 0]), "dM_dtheta1c_N_m_per_rad": float(d[1, 1]),
                "control_phase_deg": math.degrees(self.delta),
                "pitch_moment_N_m_per_rad": float(self.pitch_moment)}


def control_phase(rotor, hub: HubMotion, controls: RotorControls, step: float = math.radians(0.5),
                  **periodic_kw) -> ControlPhase:
    """The control phase angle of ``rotor`` (any rotor of the contract) at (hub, controls), from central
    differences of its mean hub loads (``periodic_mean``) with cyclic steps of ``step`` [rad]."""
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"control_phase: step must be > 0 rad, got {step!r}")
    base = rotor.get_state() if hasattr(rotor, "get_state") else None

    def moments(d1s, d1c):
        if base is not None:
            rotor.set_state(base)
        c = controls._replace(theta1s=controls.theta1s + d1s, theta1c=controls.theta1c + d1c)
        return np.asarray(rotor.periodic_mean(hub, c, **periodic_kw), float)[3:5]

    D = np.column_stack([(moments(step, 0.0) - moments(-step, 0.0)) / (2 * step),
                         (moments(0.0, step) - moments(0.0, -step)) / (2 * step)])
    if base is not None:
        rotor.set_state(base)
    delta = math.atan2(-D[0, 0], D[0, 1])  # L = 0 along (cos d, sin d)
    m = D[1, 0] * math.cos(delta) + D[1, 1] * math.sin(delta)
    if m < 0.0:  # the direction that pitches nose up for k > 0
        delta = math.atan2(-math.sin(delta), -math.cos(delta))
        m = -m
    return ControlPhase(D, delta, float(m))

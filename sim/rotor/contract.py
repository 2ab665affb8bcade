"""The rotor contract: what the airframe gives a main-rotor model and what it gets back.

Two implementations: the full nonlinear aeroelastic rotor
(:class:`sim.rotor.aeroelastic.rotor.AeroelasticRotor`)
and the reduced-order rotor read from a rotor database (``sim/rotor/rom.py``). The airframe only sees
this module.

Frames and signs (see :mod:`sim.conventions`): shaft axes x forward, y right, z down along the shaft,
origin at the hub centre; the rotor turns anticlockwise seen from above (angular velocity -Omega about
shaft z); azimuth psi from the tail in the direction of rotation.

Hub loads are the forces and moments ON the airframe AT the hub centre in shaft axes,
``(X, Y, Z, L, M, N)`` [N, N m]; thrust is ``T = -Z``; the rotor torque appears as ``N > 0`` (the blades
drag the hub round clockwise seen from above, i.e. nose right) and the shaft power is ``N * Omega``.

Sense of rotation (``Rotor.sense``): +1 is the reference rotor above (anticlockwise seen from above);
-1 turns clockwise. A clockwise rotor is the mirror image of the reference rotor in the shaft x-z plane
(mirror-image blades, the same sections, pitch nose up): the equations of motion are those of the
reference rotor with every vector reflected, ``y -> -y``. Its loads at a hub motion are therefore the
reflected loads of the reference rotor at the reflected hub motion (:func:`mirror_hub_motion`,
:func:`mirror_loads`): velocities and forces change the sign of their y component, angular velocities,
angular accelerations and moments (axial vectors) the signs of their x and z components. Azimuth,
blade pitches and blade deflections are each rotor's own: psi from the tail in its direction of rotation,
``theta1s``/``theta1c`` on that azimuth, flap up, lag back. So the same pitches give the mirror-image
response, and the torque of a clockwise rotor appears as ``N < 0``; its shaft power is ``-N * Omega``
(:func:`shaft_power`).
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from sim.conventions import G0

__all__ = ["HubMotion", "RotorControls", "Rotor", "steady_hub_motion", "HUB_LOAD_NAMES", "HUB_LOAD_UNITS",
           "MIRROR_VECTOR", "MIRROR_AXIAL", "MIRROR_LOADS", "MIRROR_HUB_COMPONENTS", "mirror_hub_motion",
           "mirror_loads", "check_sense", "shaft_power"]

HUB_LOAD_NAMES = ("X", "Y", "Z", "L", "M", "N")
HUB_LOAD_UNITS = ("N", "N", "N", "N m", "N m", "N m")


class HubMotion(NamedTuple):
    """Motion of the hub (shaft axes) and the air it moves through.

    Fields
    ------
    vel : (3,) velocity of the hub centre relative to the air [m/s] (forward flight: vel[0] > 0;
        climb: vel[2] < 0). Induced velocity is the rotor's business, not part of this.
    omega_b : (3,) angular velocity of the shaft frame relative to inertial space [rad/s] (p, q, r).
    acc : (3,) specific force at the hub [m/s^2]: linear acceleration minus gravity, i.e. what an
        accelerometer at the hub reads (hover at rest: (0, 0, -g)). Gravity on the blades enters here.
    alpha : (3,) angular acceleration of the shaft frame [rad/s^2].
    rho : air density [kg/m^3].
    a : speed of sound [m/s].
    """

    vel: np.ndarray
    omega_b: np.ndarray
    acc: np.ndarray
    alpha: np.ndarray
    rho: float
    a: float


class RotorControls(NamedTuple):
    """Blade pitch controls (Padfield: theta = theta0 + theta_tw r/R + theta1s sin psi + theta1c cos psi,
    theta0 at r = 0, theta1s < 0 forward cyclic) [rad] and the rotor speed ``omega`` [rad/s]."""

    theta0: float
    theta1s: float
    theta1c: float
    omega: float


MIRROR_VECTOR = np.array([1.0, -1.0, 1.0])
"""Reflection y -> -y of a (polar) vector: velocity, acceleration, force."""
MIRROR_AXIAL = np.array([-1.0, 1.0, -1.0])
"""The same reflection of an axial vector: angular velocity and acceleration, moment."""
MIRROR_LOADS = np.concatenate((MIRROR_VECTOR, MIRROR_AXIAL))
"""Reflection of the hub loads (X, Y, Z, L, M, N)."""
MIRROR_HUB_COMPONENTS = np.concatenate((MIRROR_VECTOR, MIRROR_AXIAL, MIRROR_VECTOR, MIRROR_AXIAL))
"""Reflection of the 12 hub-motion components (vel, omega_b, acc, alpha)."""


def check_sense(sense) -> int:
    """``sense`` as +1 (anticlockwise seen from above, the reference) or -1 (clockwise); ``ValueError``
    otherwise."""
    if sense not in (1, -1) or isinstance(sense, bool):
        raise ValueError(f"sense of rotation must be +1 (anticlockwise seen from above) or -1 (clockwise), "
                         f"got {sense!r}")
    return int(sense)


def mirror_hub_motion(hub: HubMotion) -> HubMotion:
    """The hub motion reflected in the shaft x-z plane (module docstring); an involution."""
    return HubMotion(vel=np.asarray(hub.vel, float) * MIRROR_VECTOR,
                     omega_b=np.asarray(hub.omega_b, float) * MIRROR_AXIAL,
                     acc=np.asarray(hub.acc, float) * MIRROR_VECTOR,
                     alpha=np.asarray(hub.alpha, float) * MIRROR_AXIAL, rho=hub.rho, a=hub.a)


def mirror_loads(loads) -> np.ndarray:
    """Hub loads (6,) or (n, 6) reflected in the shaft x-z plane (module docstring)."""
    return np.asarray(loads, dtype=float) * MIRROR_LOADS


def shaft_power(loads, omega: float, sense: int = 1) -> float:
    """Shaft power [W] from the hub loads (6,) of a rotor turning with ``sense`` at ``omega`` [rad/s]."""
    return float(sense * loads[5] * omega)


def steady_hub_motion(
    speed: float, shaft_angle: float, rho: float = 1.225, a: float = 340.294, climb: float = 0.0
) -> HubMotion:
    """Hub motion of steady straight flight at airspeed ``speed`` [m/s] with the shaft pitched
    ``shaft_angle`` [rad] nose up (positive = disc tilted aft relative to the flight path), flight path
    angle from ``climb`` [m/s] (positive up). Gravity is included in ``acc`` (specific force, 1 g).

    The shaft is pitched by ``shaft_angle`` from the vertical (its x axis from the horizontal), in the
    plane of symmetry; in level flight that is the angle to the flight path. The climb rate gives the
    vertical component of the velocity relative to the air.
    """
    if not (math.isfinite(speed) and math.isfinite(shaft_angle) and math.isfinite(climb)):
        raise ValueError(
            f"steady_hub_motion: non-finite speed/shaft angle/climb ({speed}, {shaft_angle}, {climb})"
        )
    if speed < 0.0:
        raise ValueError(f"steady_hub_motion: speed must be >= 0, got {speed} m/s")
    # air-relative velocity in horizontal axes (x fwd, z down) is (V_h, 0, -climb); rotate by the shaft angle
    vh = math.sqrt(max(speed * speed - climb * climb, 0.0)) if speed > abs(climb) else 0.0
    vx, vz = vh, -climb
    ca, sa = math.cos(shaft_angle), math.sin(shaft_angle)
    # shaft pitched nose up by alpha_s: v_shaft = Ry(alpha_s)^T v
    vel = np.array([ca * vx - sa * vz, 0.0, sa * vx + ca * vz])
    g_shaft = np.array([-sa * G0, 0.0, ca * G0])
    return HubMotion(
        vel=vel, omega_b=np.zeros(3), acc=-g_shaft, alpha=np.zeros(3), rho=float(rho), a=float(a)
    )


@runtime_checkable
class Rotor(Protocol):
    """What a main-rotor model offers the airframe."""

    n_states: int
    sense: int
    """+1 anticlockwise seen from above (the reference), -1 clockwise (module docstring)."""

    def reset(self, trim_state=None) -> None:
        """Reset the internal states (to a given trim state, or to rest)."""

    def step(self, hub: HubMotion, controls: RotorControls, dt: float) -> np.ndarray:
        """Advance the rotor's own states by ``dt`` [s] (sub-stepping inside) and return the hub loads
        (6,) at the end of the step."""

    @property
    def loads(self) -> np.ndarray:
        """The last hub loads (6,)."""

    @property
    def state_channels(self):
        """Telemetry channels (tuple of :class:`sim.io.frame.Channel`) of the rotor states."""

    def state_values(self) -> np.ndarray:
        """Current values of :attr:`state_channels`."""

    def periodic_mean(self, hub: HubMotion, controls: RotorControls) -> np.ndarray:
        """Mean hub loads (6,) over one revolution at a steady condition (periodic steady state)."""

    @property
    def torque(self) -> float:
        """Rotor shaft torque [N m] (= N of the last loads)."""

    @property
    def power(self) -> float:
        """Shaft power [W]."""

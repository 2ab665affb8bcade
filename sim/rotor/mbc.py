"""Multi-blade coordinates and the linear state model of the full aeroelastic rotor in them.

The full model integrates every blade on its own (``sim.rotor.aeroelastic.dynamics``): its state is
periodic and its equations have periodic coefficients. Over the blades the multi-blade coordinate
transform (Coleman; Johnson, *Rotorcraft Aeromechanics*, 2013, sec. 15.4) turns the rotating modal
amplitudes q_b of blade b (own azimuth psi_b = psi + 2 pi b / N_b, in the rotor's direction of rotation)
into the non-rotating

    q_b = q_0 + sum_{n=1}^{N} (q_nc cos n psi_b + q_ns sin n psi_b) + q_d (-1)^b,   N = (N_b - 1) // 2

(``q_d`` only for an even N_b): collective, cyclic (the tip-path-plane tilts for a flap mode: q_1c
forward/aft, q_1s sideways) and differential coordinates, whose equations have constant coefficients
in hover (an axisymmetric rotor with N_b >= 3) and N_b/rev-periodic ones in forward flight.

:func:`linear_model` linearises the full model about its periodic steady state in these coordinates:
states ``[Q (N_b n), dQ/dt (N_b n), lambda (3)]`` (per mode k of the blade, the MBC coordinates, their
rates, and the Pitt-Peters inflow states), inputs the 12 hub-motion components and 3 blade pitches of
``sim.linearize`` (:data:`sim.linearize.HUB_COMPONENTS`), outputs the 6 hub loads (shaft axes):

    Y' = A Y + B [h; c],   dloads = C Y + D [h; c]

The Jacobians of the compiled kernel's derivative and loads (``dynamics.evaluate``) are taken by
central differences at the periodic solution at ``n_azimuth`` azimuths over one revolution, transformed
to MBC (``dQ/dt``, ``d2Q/dt2`` from the blades' rates and accelerations with the transform's own
derivatives, rotor speed constant) and averaged: exact in hover (time-invariant there), the
constant-coefficient approximation in forward flight (Johnson sec. 15.4.3). The blade-pitch RATE terms
of the aerodynamics and inertia (the kernel's input slopes) are left out, as a state model with the
pitches as inputs cannot hold them. A clockwise rotor (``sense = -1``) is the mirror image
(``sim.rotor.contract``): its model is the reference rotor's at the reflected hub motion with reflected
inputs and outputs; its coordinates are on its own azimuth.

:class:`MultiBladeRotor` wraps an :class:`~sim.rotor.aeroelastic.rotor.AeroelasticRotor` with this
``linear_model`` and the state names, so that ``sim.linearize`` keeps the rotor's states (flap, lag,
torsion in MBC and inflow).
"""

from __future__ import annotations

import math

import numpy as np

from sim.rotor.contract import (
    MIRROR_HUB_COMPONENTS,
    MIRROR_LOADS,
    HubMotion,
    RotorControls,
    mirror_hub_motion,
)

__all__ = ["mbc_matrix", "mbc_names", "MultiBladeRotor", "linear_model", "coordinate_of"]

INPUT_STEPS = np.r_[[1e-3] * 3, [1e-4] * 3, [1e-3] * 3, [1e-3] * 3, [1e-5] * 3]
"""Central-difference half-steps of the 15 inputs (m/s, rad/s, m/s^2, rad/s^2, rad)."""


def _harmonics(nb: int) -> list[tuple[str, int]]:
    """The MBC coordinates of ``nb`` blades: ("0", 0), ("nc", n), ("ns", n) ..., ("d", 0)."""
    out = [("0", 0)]
    for n in range(1, (nb - 1) // 2 + 1):
        out += [("c", n), ("s", n)]
    if nb % 2 == 0:
        out.append(("d", 0))
    return out


def mbc_matrix(nb: int, psi: float):
    """(T, dT, ddT) (nb, nb): blade b's rotating coordinate q_b = T[b] @ Q at azimuth ``psi`` of blade 1,
    and the derivatives of T with respect to psi (module docstring)."""
    T = np.empty((nb, nb))
    dT = np.empty((nb, nb))
    ddT = np.empty((nb, nb))
    for b in range(nb):
        pb = psi + 2.0 * math.pi * b / nb
        for j, (kind, n) in enumerate(_harmonics(nb)):
            if kind == "0":
                T[b, j], dT[b, j], ddT[b, j] = 1.0, 0.0, 0.0
            elif kind == "c":
                c, s = math.cos(n * pb), math.sin(n * pb)
                T[b, j], dT[b, j], ddT[b, j] = c, -n * s, -n * n * c
            elif kind == "s":
                c, s = math.cos(n * pb), math.sin(n * pb)
                T[b, j], dT[b, j], ddT[b, j] = s, n * c, -n * n * s
            else:
                T[b, j], dT[b, j], ddT[b, j] = (-1.0) ** b, 0.0, 0.0
    return T, dT, ddT


def _coordinate_label(kind: str, n: int) -> str:
    return {"0": "0", "c": f"{n}c", "s": f"{n}s", "d": "d"}[kind]


def mbc_names(modes, nb: int, prefix: str = "") -> list[str]:
    """State names of :func:`linear_model`: for each blade mode (``flap1``, ``lag1``, ``torsion1``) and MBC
    coordinate (``0``, ``1c``, ``1s`` ..., ``d``) ``<prefix><mode>_<coord>``, then their rates
    (``..._dot``), then ``<prefix>lambda0``, ``lambda_s``, ``lambda_c``."""
    labels = [_coordinate_label(k, n) for k, n in _harmonics(nb)]
    q = [f"{prefix}{kind}{idx}_{lab}" for kind, idx in zip(modes.kinds, modes.kind_index, strict=True)
         for lab in labels]
    return q + [f"{nm}_dot" for nm in q] + [f"{prefix}lambda0", f"{prefix}lambda_s", f"{prefix}lambda_c"]


def coordinate_of(name: str) -> tuple[str, str, bool] | None:
    """(mode kind ``flap``/``lag``/``torsion``, MBC coordinate ``0``/``1c``/``1s``/``d``, is a rate) of an
    :func:`mbc_names` state name without its prefix, or None for an inflow state."""
    rate = name.endswith("_dot")
    base = name[:-4] if rate else name
    if "_" not in base:
        return None
    mode, coord = base.rsplit("_", 1)
    for kind in ("flap", "lag", "torsion"):
        if mode.startswith(kind) and mode[len(kind):].isdigit():
            return kind, coord, rate
    return None


def _blade_index(nb: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays: (blade, mode) -> position in the kernel state (q then qd), and in the MBC state."""
    return np.arange(nb * n).reshape(nb, n), np.arange(nb * n).reshape(n, nb)


class _Transform:
    """The MBC state Y <-> the kernel state y at one azimuth (rotor speed ``om``)."""

    def __init__(self, nb: int, n: int, psi: float, om: float):
        self.nb, self.n, self.om = nb, n, om
        self.T, self.dT, self.ddT = mbc_matrix(nb, psi)
        self.Tinv = np.linalg.inv(self.T)

    def to_blades(self, Y):
        """Kernel state y from the MBC state Y (module docstring)."""
        nb, n, om = self.nb, self.n, self.om
        Q = Y[: nb * n].reshape(n, nb)
        Qd = Y[nb * n: 2 * nb * n].reshape(n, nb)
        q = (self.T @ Q.T)  # (nb, n)
        qd = self.T @ Qd.T + om * (self.dT @ Q.T)
        return np.concatenate((q.ravel(), qd.ravel(), Y[2 * nb * n:]))

    def to_mbc(self, y):
        nb, n, om = self.nb, self.n, self.om
        q = y[: nb * n].reshape(nb, n)
        qd = y[nb * n: 2 * nb * n].reshape(nb, n)
        Q = self.Tinv @ q  # (nb, n): rows MBC coordinates
        Qd = self.Tinv @ (qd - om * (self.dT @ Q))
        return np.concatenate((Q.T.ravel(), Qd.T.ravel(), y[2 * nb * n:]))

    def mbc_rates(self, Y, dy):
        """dY/dt from the MBC state and the kernel derivative dy = (qd, qdd, lambda_dot)."""
        nb, n, om = self.nb, self.n, self.om
        Q = Y[: nb * n].reshape(n, nb).T
        Qd = Y[nb * n: 2 * nb * n].reshape(n, nb).T
        qdd = dy[nb * n: 2 * nb * n].reshape(nb, n)
        Qdd = self.Tinv @ (qdd - 2.0 * om * (self.dT @ Qd) - om * om * (self.ddT @ Q))
        return np.concatenate((Qd.T.ravel(), Qdd.T.ravel(), dy[2 * nb * n:]))


def linear_model(rotor, hub: HubMotion, controls: RotorControls, n_azimuth: int | None = None,
                 step_scale: float = 1.0, periodic=None):
    """(A, B, C, D) of the full rotor ``rotor`` (an ``AeroelasticRotor``) in MBC about its periodic steady
    state at (hub, controls) (module docstring); ``n_azimuth`` samples over a revolution (default 4 N_b,
    exact for the N_b/rev-periodic coefficients' harmonics below 4 N_b/rev); ``periodic``: a
    ``PeriodicResult`` with stored states at this condition
    (computed when None). The rotor is left in that periodic state."""
    psi_s, y_s = _periodic_states(rotor, hub, controls, periodic)
    ref_hub = mirror_hub_motion(hub) if rotor.sense < 0 else hub
    A, B, C, D = _linear_reference(rotor, ref_hub, controls, psi_s, y_s, n_azimuth, step_scale)
    if rotor.sense < 0:
        mh = np.r_[MIRROR_HUB_COMPONENTS, 1.0, 1.0, 1.0]
        return A, B * mh, MIRROR_LOADS[:, None] * C, MIRROR_LOADS[:, None] * D * mh
    return A, B, C, D


def _periodic_states(rotor, hub, controls, periodic):
    """(psi (n,), y (n, ny)) of the periodic revolution at (hub, controls): the kernel's own states (those
    of the reference rotor at the reflected motion for a clockwise one)."""
    from sim.rotor.aeroelastic.trim import periodic_state

    if periodic is None or periodic.rev.y is None:
        periodic_state(rotor, hub, controls, tol=1e-9, per_tol=1e-6)
        rev = rotor.march(hub, controls, rotor.steps_per_rev, store_states=True)
    else:
        rev = periodic.rev
    return rev.psi, rev.y


def _linear_reference(rotor, hub, controls, psi_s, y_s, n_azimuth, step_scale):
    """The Jacobians of the kernel (the reference rotor) at its periodic states ``y_s`` at azimuths
    ``psi_s``, averaged (module docstring); ``hub`` in the kernel's (reference) shaft axes."""
    from sim.rotor.aeroelastic import dynamics as dyn
    from sim.rotor.aeroelastic.rotor import input_row

    P, tab = rotor.model.params, rotor.model.table
    nb, n = P.nb, P.n
    om = float(controls.omega)
    ny = 2 * nb * n + 3
    n_psi = min(len(psi_s), 4 * nb if n_azimuth is None else int(n_azimuth))
    pick = np.linspace(0, len(psi_s), n_psi, endpoint=False).astype(int)
    row0 = input_row(hub, controls)
    cols = np.r_[dyn.IN_VEL + np.arange(3), dyn.IN_OMEGA_HUB + np.arange(3), dyn.IN_ACC + np.arange(3),
                 dyn.IN_ALPHA_HUB + np.arange(3), dyn.IN_THETA0, dyn.IN_THETA1S, dyn.IN_THETA1C]
    dy = np.empty(ny)
    hub6 = np.empty(6)
    hub_a = np.empty(6)
    root = np.empty((nb, 6))
    tip = np.empty((nb, 3))
    q_scale = P.q_limit  # per mode
    A = np.zeros((ny, ny))
    B = np.zeros((ny, 15))
    C = np.zeros((6, ny))
    D = np.zeros((6, 15))

    def f(tr, Y, psi, row):
        y = tr.to_blades(Y)
        dyn.evaluate(P, tab, np.ascontiguousarray(y), psi, row, dy, hub6, hub_a, root, tip)
        return tr.mbc_rates(Y, dy), hub6.copy()

    for k in pick:
        psi = float(psi_s[k])
        tr = _Transform(nb, n, psi, om)
        Y0 = tr.to_mbc(y_s[k])
        steps = np.concatenate((np.repeat(1e-5 * q_scale, nb), np.repeat(1e-5 * q_scale * om, nb),
                                [1e-6] * 3)) * step_scale
        for j in range(ny):
            Yp, Ym = Y0.copy(), Y0.copy()
            Yp[j] += steps[j]
            Ym[j] -= steps[j]
            (ap, lp), (am, lm) = f(tr, Yp, psi, row0), f(tr, Ym, psi, row0)
            A[:, j] += (ap - am) / (2 * steps[j])
            C[:, j] += (lp - lm) / (2 * steps[j])
        for j, c in enumerate(cols):
            d = INPUT_STEPS[j] * step_scale
            rp, rm = row0.copy(), row0.copy()
            rp[c] += d
            rm[c] -= d
            (ap, lp), (am, lm) = f(tr, Y0, psi, rp), f(tr, Y0, psi, rm)
            B[:, j] += (ap - am) / (2 * d)
            D[:, j] += (lp - lm) / (2 * d)
    m = float(len(pick))
    return A / m, B / m, C / m, D / m


class MultiBladeRotor:
    """An :class:`~sim.rotor.aeroelastic.rotor.AeroelasticRotor` with its linear state model in multi-blade
    coordinates (module docstring) for ``sim.linearize``: every attribute is the wrapped rotor's, plus
    :meth:`linear_model` and :attr:`linear_state_names` (``prefix`` names the rotor, e.g. ``"left_"``)."""

    def __init__(self, rotor, prefix: str = "", n_azimuth: int | None = None):
        self.rotor = rotor
        self.prefix = prefix
        self.n_azimuth = n_azimuth

    def __getattr__(self, name):
        return getattr(self.rotor, name)

    @property
    def linear_state_names(self) -> list:
        return mbc_names(self.rotor.model.modes, self.rotor.nb, self.prefix)

    def linear_model(self, hub: HubMotion, controls: RotorControls, step_scale: float = 1.0):
        return linear_model(self.rotor, hub, controls, self.n_azimuth, step_scale)

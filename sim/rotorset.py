"""The rotors of an aircraft for the compiled flight kernel: one list, any number of rotors.

Each rotor is a :class:`RotorSpec`: its name (telemetry and messages), its model (a
:class:`~sim.rotor.rom.RomRotor`, an :class:`~sim.rotor.aeroelastic.rotor.AeroelasticRotor`, or
``"disc"``: the airframe's tail-rotor actuator disc), its hub position and shaft axes in the body, its
sense of rotation, and the actuator channels of its collective and cyclic pitches (the mixing from the
inceptors to every channel is ``sim.core.flight.Actuators``). :func:`kernel_rotors` turns the list into
what :func:`sim.core.rotors.step_rotors` takes (the module docstring of :mod:`sim.core.rotors` gives the
coupling rule of each model); :func:`bo105_rotors` is the single-main-rotor helicopter (the main rotor,
then the tail rotor). The kernel works on the rotor objects' own state arrays, so after a flight the
objects hold the final state; :func:`rotor_error` turns a kernel status into the message the object's own
checks give.

A twin-rotor aircraft is two main-rotor entries, e.g. (side by side, turning opposite ways)::

    RotorSpec("left rotor", rom_a, r_hub=(x, -d, z), shaft=S, sense=+1, channels=(0, 1, 2))
    RotorSpec("right rotor", rom_b, r_hub=(x, +d, z), shaft=S, sense=-1, channels=(3, 4, 5))

with six actuator channels and their mixing; each entry's loads and states are recorded under its name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.core.rotors import (
    N_TRACE,
    ROTOR_RATE_FILTER_RAD_S,
    RS_FULL_CONTROL,
    RS_FULL_DIVERGED,
    RS_FULL_HUB,
    RS_ROM_ERROR,
    FullEntry,
    RomEntry,
    rate_filter_coefficients,
    rotor_set,
)
from sim.rotor.contract import HubMotion, RotorControls

__all__ = ["RotorSpec", "KernelRotors", "kernel_rotors", "bo105_rotors", "rotor_error", "uses_rate_filter",
           "RotorRateFilter", "ROTOR_RATE_FILTER_RAD_S", "SENSE_MODEL", "trace_hubs"]

SENSE_MODEL = 1
"""The sense of rotation both shipped rotor models compute: +1, anticlockwise seen from above
(``sim.rotor.contract``)."""


@dataclass
class RotorSpec:
    """One rotor of the aircraft.

    ``name``: how telemetry and messages call it (the first rotor's loads and flight parameters are the
    record's ``hub_*`` and ``mu_*`` channels, any other's ``<name>_hub_X`` ...); ``model``: the rotor
    object, or ``"disc"`` for the tail rotor the airframe carries (``sim.core.tail_rotor``; its position and
    sense are the airframe's, ``ap.tr``); ``r_hub`` (3,) hub centre from the reference point, body axes
    [m]; ``shaft`` (3, 3) ``S`` with ``v_shaft = S v_body``; ``sense`` +1 anticlockwise seen from above
    (from the shaft's -z), -1 clockwise; ``channels``: the actuator channels of (theta0, theta1s,
    theta1c) (-1: none), for a disc its collective's only; ``omega`` rotor speed [rad/s]."""

    name: str
    model: object
    r_hub: np.ndarray = field(default_factory=lambda: np.zeros(3))
    shaft: np.ndarray = field(default_factory=lambda: np.eye(3))
    sense: int = 1
    channels: tuple = (0, 1, 2)
    omega: float = 0.0

    @property
    def kind(self) -> str:
        if isinstance(self.model, str):
            return self.model
        if hasattr(self.model, "frame_arrays"):
            return "rom"
        if hasattr(self.model, "get_state") and hasattr(self.model, "model"):
            return "full"
        raise TypeError(f"rotor {self.name!r}: model {type(self.model).__name__} cannot be flown in the "
                        "compiled loop (a RomRotor, an AeroelasticRotor or 'disc')")


def bo105_rotors(cfg, ap, main_rotor) -> list[RotorSpec]:
    """The rotors of a single-main-rotor helicopter: the main rotor ``main_rotor`` at ``ap``'s hub and shaft
    (channels theta0, theta1s, theta1c = 0, 1, 2), then the tail rotor disc (channel 3)."""
    return [RotorSpec("main rotor", main_rotor, np.array(ap.r_hub, float), np.array(ap.body_to_shaft, float),
                      SENSE_MODEL, (0, 1, 2), float(cfg.main_rotor.omega)),
            RotorSpec("tail rotor", "disc", np.array(ap.tr.r, float), np.eye(3), int(ap.tr.spin), (3, -1, -1),
                      float(ap.tr.omega))]


class KernelRotors:
    """The kernel's view of a rotor list (:func:`kernel_rotors`): ``rs`` (``sim.core.rotors.RotorSet``),
    ``roms``/``fulls`` (tuples of entries or None), ``specs`` (the frame-stepped rotors, in the kernel's
    order), ``tail_channel`` (the disc's collective channel, -1: none)."""

    def __init__(self, specs, rs, roms, fulls, tail_channel):
        self.specs = specs
        self.rs = rs
        self.roms = roms
        self.fulls = fulls
        self.tail_channel = tail_channel

    def start(self) -> None:
        """Before a flight: the rate low-passes start at their next input, the flags as the objects have
        them."""
        for e in self.fulls or ():
            e.filt_on[0] = 0
        for i, sp in enumerate(self.specs):
            f = 1 if getattr(sp.model, "out_of_envelope", False) else 0
            self.rs.flag[i] = f
            self.rs.flag_seen[i] = f

    def trace(self, n_frames: int) -> np.ndarray:
        """A trace buffer of ``n_frames`` rows for the kernel (``sim.core.rotors.N_TRACE`` columns)."""
        return np.full((n_frames, len(self.specs), N_TRACE), np.nan)


def kernel_rotors(specs, dt: float) -> KernelRotors:
    """The frame-stepped rotors of ``specs`` (every entry but the disc) for the kernel at frame length
    ``dt`` [s]."""
    stepped = [s for s in specs if s.kind != "disc"]
    discs = [s for s in specs if s.kind == "disc"]
    if len(discs) > 1:
        raise ValueError("kernel_rotors: at most one tail-rotor disc (its inflow is one airframe state)")
    if not stepped:
        raise ValueError("kernel_rotors: no main rotor")
    for s in stepped:
        if s.sense not in (1, -1):
            raise ValueError(f"rotor {s.name!r}: sense must be +1 or -1, got {s.sense!r}")
        own = getattr(s.model, "sense", SENSE_MODEL)
        if own not in (SENSE_MODEL, s.sense):  # the kernel mirrors; a model object may know its sense too
            raise ValueError(f"rotor {s.name!r}: its model turns with sense {own:+d}, the rotor {s.sense:+d}")
        if not (math.isfinite(s.omega) and s.omega > 0.0):
            raise ValueError(f"rotor {s.name!r}: rotor speed omega = {s.omega!r} rad/s must be > 0")
    rs = rotor_set([s.r_hub for s in stepped], [s.shaft for s in stepped],
                   [0.0 if s.sense == SENSE_MODEL else 1.0 for s in stepped], [s.omega for s in stepped],
                   [s.channels for s in stepped])
    roms, fulls = [], []
    for i, s in enumerate(stepped):
        if s.kind == "rom":
            m, w, st, radius, tau, has_a2, loads = s.model.frame_arrays()
            roms.append(RomEntry(i, m, w, st, float(radius), float(tau), bool(has_a2), loads))
        else:
            fulls.append(full_entry(i, s.model, s.omega, dt))
    tail = discs[0].channels[0] if discs else -1
    return KernelRotors(stepped, rs, tuple(roms) or None, tuple(fulls) or None, int(tail))


def full_entry(i: int, rotor, omega: float, dt: float) -> FullEntry:
    """The kernel entry of an :class:`~sim.rotor.aeroelastic.rotor.AeroelasticRotor` at place ``i``: its
    own state arrays, output buffers for the sub-steps of a frame of ``dt`` [s] at ``omega`` [rad/s] (as
    ``AeroelasticRotor.step``: sub-steps no longer than its azimuth step), its control range and the rate
    low-pass."""
    rotor.check_controls(RotorControls(*(0.5 * (lo + hi) for lo, hi in rotor.model.control_range), omega))
    n_sub = max(1, int(math.ceil(omega * dt / rotor.dpsi - 1e-9)))
    from sim.rotor.aeroelastic import dynamics as dyn

    nb, ny = rotor.nb, rotor.n_states
    cr = rotor.model.control_range
    return FullEntry(
        i, rotor.model.params, rotor.model.table, rotor.y, rotor.clock, rotor._hist, rotor._hist_info,
        np.zeros((1, dyn.N_INPUT)), np.empty(n_sub), np.empty(n_sub), np.empty((n_sub, 6)),
        np.empty((n_sub, 6)), np.empty((n_sub, nb, 6)), np.empty((n_sub, nb, 3)), np.empty((n_sub, 3)),
        np.empty((0, ny)),
        np.zeros(4, np.int64), np.zeros(1, np.int64), n_sub, dt / n_sub,
        np.array([c[0] for c in cr], float), np.array([c[1] for c in cr], float),
        rate_filter_coefficients(dt), np.zeros((3, 2)), np.zeros(1, np.int64), rotor._loads)


def hub_motion_of(hm) -> HubMotion:
    """A :class:`~sim.rotor.contract.HubMotion` of a hub-motion vector (N_HUB_MOTION,) (copies)."""
    hm = np.asarray(hm, float)
    return HubMotion(hm[0:3].copy(), hm[3:6].copy(), hm[6:9].copy(), hm[9:12].copy(), float(hm[12]),
                     float(hm[13]))


def rotor_error(kr: KernelRotors, i: int, code: int, dt: float, t_end: float) -> str:
    """The message of a failed step of rotor ``i`` (kernel code ``code``) in the frame of length ``dt`` [s]
    ending at ``t_end`` [s]: what the rotor object's own checks raise on the hub motion and pitches the
    kernel gave it, with the time and the rotor's name."""
    spec = kr.specs[i]
    rs = kr.rs
    hm = rs.hm[i]
    th = rs.pitch[i]
    ctl = RotorControls(float(th[0]), float(th[1]), float(th[2]), float(rs.omega[i]))
    rotor = spec.model
    try:
        if code == RS_ROM_ERROR:
            rotor.frame_status(int(rs.status[i]), hm, tuple(ctl), dt)
        elif code in (RS_FULL_HUB, RS_FULL_CONTROL):
            rotor.check_hub(hub_motion_of(hm))
            rotor.check_controls(ctl)
        elif code == RS_FULL_DIVERGED:
            e = next(e for e in kr.fulls if e.i == i)
            raise _full_divergence(rotor, e)
    except ValueError as err:
        return f"t = {t_end:.3f} s: {spec.name}: {err}"
    except RuntimeError as err:  # RotorDivergence (its message has the time)
        return f"{spec.name} diverged: {err}"
    return f"t = {t_end:.3f} s: {spec.name}: step failed (kernel code {code}, status {int(rs.status[i])})"


def _full_divergence(rotor, e: FullEntry):
    """The ``RotorDivergence`` of a full rotor's march that stopped (``AeroelasticRotor.step``'s)."""
    from sim.rotor.aeroelastic.rotor import RunResult

    k = int(e.k_done[0])
    res = RunResult(e.out_t[:k].copy(), e.out_psi[:k].copy(), e.out_hub[:k].copy(), e.out_hub_a[:k].copy(),
                    e.out_root[:k].copy(), e.out_tip[:k].copy(), e.out_lam[:k].copy(), None,
                    np.repeat(e.row, k, axis=0), e.dt_sub)
    return rotor._divergence(e.status, res)


def trace_hubs(trace: np.ndarray):
    """(HubMotion list, RotorControls list, loads (n, 6)) of one rotor's trace (n, N_TRACE)."""
    from sim.core.airframe import N_HUB_MOTION

    hubs = [hub_motion_of(r[:N_HUB_MOTION]) for r in trace]
    ctls = [RotorControls(*(float(v) for v in r[N_HUB_MOTION:N_HUB_MOTION + 4])) for r in trace]
    return hubs, ctls, np.array(trace[:, N_HUB_MOTION + 4:], float)


def uses_rate_filter(rotor) -> bool:
    """Whether the loop low-passes the body rates given to this rotor (a time-marching rotor, one with
    ``get_state``: the full aeroelastic model; ``sim.core.rotors``). :mod:`sim.linearize` puts the same
    filter in its linear model."""
    return hasattr(rotor, "get_state")


class RotorRateFilter:
    """The rate low-pass of :mod:`sim.core.rotors` in Python (its slow twin): critically damped second
    order, ``y'' + 2 w y' + w^2 y = w^2 u`` (w = :data:`ROTOR_RATE_FILTER_RAD_S`), on the three body rates,
    exact for inputs held over the frame, started at the first input."""

    def __init__(self, dt: float, cutoff: float = ROTOR_RATE_FILTER_RAD_S):
        c = rate_filter_coefficients(dt, cutoff).tolist()
        self.p00, self.p01, self.p10, self.p11, self.g0, self.g1 = c
        self.y = None  # value and rate of each axis

    def apply(self, rates: np.ndarray) -> None:
        """Filter ``rates`` (3,) in place: advance over the frame with this input held, return the value
        at its end (no extra frame of delay)."""
        if self.y is None:
            self.y = [[float(u), 0.0] for u in rates]
        for i, yi in enumerate(self.y):
            u = float(rates[i])
            y0 = self.p00 * yi[0] + self.p01 * yi[1] + self.g0 * u
            yi[1] = self.p10 * yi[0] + self.p11 * yi[1] + self.g1 * u
            yi[0] = y0
            rates[i] = y0

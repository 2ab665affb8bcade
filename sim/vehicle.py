"""The vehicle with any number of main rotors: each rotor at its hub with its shaft and sense of rotation,
its blade pitches from the control mixing, the loads of all of them on the airframe.

An :class:`Vehicle` holds the aircraft configuration, one rotor model per ``[[main_rotors]]`` entry (any
object of the rotor contract, ``sim.rotor.contract``) and the airframe parameters
(:func:`sim.airframe.airframe_params`). The rotors' loads reach the airframe as the flight kernel sums
them (``sim.core.rotors``):

    F_b = S_i^T F_i,   M_b = S_i^T M_i + r_i x F_b      (summed over the rotors i)

with ``r_i`` the hub position and ``S_i`` the body-to-shaft matrix of rotor i (``MainRotorEntry``)
(:func:`sim.airframe.rotor_loads_body`, :func:`sim.core.airframe.shaft_to_body_loads`), and the hub
motion of rotor i is the airframe's hub kinematics at ``r_i`` in the axes ``S_i``
(:func:`sim.core.airframe.hub_motion_at`). The mixing ``pitch = offset + M (stick_lat, stick_lon,
collective, pedal)`` gives every rotor's (theta0, theta1s, theta1c) (each on its own azimuth) and the tail
rotor's collective; pitches are held inside each rotor's control ranges.

This is the vehicle of trim and linearisation; in flight the compiled loop steps the same rotors
(:meth:`Vehicle.rotor_specs`, :meth:`Vehicle.actuator_channels`: ``sim.loop.Flight``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.airframe import (
    airframe_params,
    derivs,
    derivs_body,
    hub_motion_array,
    hub_position,
    is_multi_rotor,
    rotor_loads_body,
)
from sim.config.aircraft import INCEPTORS, ROTOR_PITCHES, TAIL_PITCH
from sim.rotor.contract import HubMotion, RotorControls

__all__ = ["Vehicle", "RotorPlace", "make_rotors", "INCEPTOR_LOWER", "INCEPTOR_UPPER"]

INCEPTOR_LOWER = np.array([-1.0, -1.0, 0.0, -1.0])
"""Lower end stops of (stick_lat, stick_lon, collective, pedal)."""
INCEPTOR_UPPER = np.array([1.0, 1.0, 1.0, 1.0])


class RotorPlace(NamedTuple):
    """Where rotor ``name`` sits: hub position ``r`` (3,) [m] from the CG and body-to-shaft matrix ``S``
    (3, 3), ``sense`` of rotation, rotor speed ``omega`` [rad/s] and radius [m], the mixing rows of its
    (theta0, theta1s, theta1c) and their limits ``lo``, ``hi`` (3,) [rad]."""

    name: str
    r: np.ndarray
    S: np.ndarray
    sense: int
    omega: float
    radius: float
    rows: np.ndarray
    lo: np.ndarray
    hi: np.ndarray


def make_rotors(cfg, model: str | None = None, database=None, **kw) -> list:
    """One rotor model per main rotor of ``cfg``: ``model`` ``"rom"`` | ``"full"`` for all of them, or
    None for each rotor's own (``[[main_rotors]] model``; ``rom`` for the single-rotor layout).
    ``database`` overrides every ROM rotor's database file; ``kw`` go to the rotor constructors (e.g.
    ``dpsi_deg`` for the full model, ``param_time_constant`` for the ROM)."""
    out = []
    for i, e in enumerate(cfg.rotors):
        kind = model or e.placement.model
        c = cfg.for_rotor(i)
        if kind == "full":
            from sim.rotor.aeroelastic.rotor import AeroelasticRotor

            out.append(AeroelasticRotor(c, sense=e.sense, **kw))
        elif kind == "rom":
            from sim.rotor.rom import RomRotor

            db = database if database is not None else e.placement.database
            out.append(RomRotor(db, config=c, sense=e.sense, **kw))
        else:
            raise ValueError(f"unknown rotor model {kind!r} for main rotor {e.name!r}: use 'full' or 'rom'")
    return out


class Vehicle:
    """An aircraft and its main-rotor models (module docstring).

    Parameters
    ----------
    cfg : AircraftConfig
    rotors : one rotor-contract object per ``cfg.rotors`` entry (:func:`make_rotors`), with the sense of
        rotation of its entry.
    ap : AirframeParams, optional (default ``airframe_params(cfg)``).
    """

    def __init__(self, cfg, rotors, ap=None):
        if len(rotors) != cfg.n_rotors:
            raise ValueError(f"{cfg.path}: {cfg.n_rotors} main rotors, {len(rotors)} rotor models given")
        self.cfg = cfg
        self.rotors = list(rotors)
        self.ap = ap if ap is not None else airframe_params(cfg)
        self.multi = is_multi_rotor(cfg)
        mx = cfg.mixing
        self.offset = mx.offset_array
        self.matrix = mx.matrix_array
        places = []
        for i, (e, rot) in enumerate(zip(cfg.rotors, self.rotors, strict=True)):
            if getattr(rot, "sense", 1) != e.sense:
                raise ValueError(f"main rotor {e.name!r} turns {e.placement.rotation} (sense {e.sense:+d}), "
                                 f"its rotor model has sense {getattr(rot, 'sense', 1):+d}")
            cr = e.main_rotor.control_range
            rows = np.array([mx.row(f"{e.name}.{p}") for p in ROTOR_PITCHES])
            lo = np.array([cr.collective[0], cr.longitudinal_cyclic[0], cr.lateral_cyclic[0]])
            hi = np.array([cr.collective[1], cr.longitudinal_cyclic[1], cr.lateral_cyclic[1]])
            r, S = ((self.ap.r_hub, self.ap.body_to_shaft) if not self.multi
                    else (hub_position(self.cfg, i), e.body_to_shaft))
            places.append(RotorPlace(e.name, np.asarray(r, float), np.ascontiguousarray(S), e.sense,
                                     float(e.main_rotor.omega), float(e.main_rotor.radius), rows, lo, hi))
        self.places = places
        self.tail_row = mx.row(TAIL_PITCH) if cfg.tail_rotor is not None else None
        if self.tail_row is not None:
            self.tail_range = tuple(cfg.tail_rotor.collective_range)
        self.rates = [float(e.main_rotor.control_range.actuator_rate) for e in cfg.rotors]

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    # ------------------------------------------------------------------ controls
    def pitches(self, inceptors) -> tuple[list, float]:
        """(per rotor (theta0, theta1s, theta1c) [rad] held inside its ranges, tail-rotor collective [rad]
        or 0 without a tail rotor) of the inceptors (stick_lat, stick_lon, collective, pedal)."""
        inc = np.asarray(inceptors, dtype=float).reshape(len(INCEPTORS))
        p = self.offset + self.matrix @ inc
        out = [np.clip(p[pl.rows], pl.lo, pl.hi) for pl in self.places]
        tail = 0.0
        if self.tail_row is not None:
            tail = float(np.clip(p[self.tail_row], *self.tail_range))
        return out, tail

    def rotor_controls(self, inceptors) -> tuple[list, float]:
        """:class:`RotorControls` of every rotor (design rotor speed) and the tail collective."""
        ps, tail = self.pitches(inceptors)
        return [RotorControls(float(p[0]), float(p[1]), float(p[2]), pl.omega)
                for p, pl in zip(ps, self.places, strict=True)], tail

    def inceptors_for(self, pitches, tail: float = 0.0) -> np.ndarray:
        """The inceptors whose mixing comes closest (least squares, in rad) to the given per-rotor
        pitches (n_rotors, 3) and tail collective: a first guess for trim."""
        want = np.zeros(len(self.offset))
        for p, pl in zip(np.atleast_2d(pitches), self.places, strict=True):
            want[pl.rows] = p
        if self.tail_row is not None:
            want[self.tail_row] = tail
        sol, *_ = np.linalg.lstsq(self.matrix, want - self.offset, rcond=None)
        return np.clip(sol, INCEPTOR_LOWER, INCEPTOR_UPPER)

    # ------------------------------------------------------------------ kinematics and loads
    def hub_motions(self, x, xdot, wind_ned=None, gust_body=None) -> list:
        """The :class:`HubMotion` of every rotor at airframe state ``x`` and derivative ``xdot``."""
        out = []
        for pl in self.places:
            h = hub_motion_array(self.ap, x, xdot, wind_ned, gust_body, r_hub=pl.r, shaft=pl.S)
            out.append(HubMotion(vel=h[0:3].copy(), omega_b=h[3:6].copy(), acc=h[6:9].copy(),
                                 alpha=h[9:12].copy(), rho=float(h[12]), a=float(h[13])))
        return out

    def body_loads(self, loads) -> np.ndarray:
        """(6,) the rotors' loads (each (6,) in its shaft axes at its hub) on the airframe, body axes about
        the reference point (:func:`sim.airframe.rotor_loads_body`); for the single-rotor layout the one
        rotor's loads as they are (the airframe kernel moves them)."""
        if not self.multi:
            return np.asarray(loads[0], dtype=float).copy()
        return rotor_loads_body(loads, [pl.r for pl in self.places], [pl.S for pl in self.places])

    def steady_loads(self, x, inceptors, **pm_kw) -> tuple[list, list]:
        """(per-rotor mean hub loads, hub motions) of a steady state ``x`` (zero body-axis derivatives)
        with the given inceptors: each rotor's ``periodic_mean``."""
        hubs = self.hub_motions(x, np.zeros(len(x)))
        ctl, _ = self.rotor_controls(inceptors)
        loads = [rot.periodic_mean(h, c, **pm_kw) for rot, h, c in zip(self.rotors, hubs, ctl, strict=True)]
        return loads, hubs

    def derivs(self, x, loads, inceptors):
        """Airframe derivative ``(xdot, diag)`` with the rotors' ``loads`` and the inceptors' tail pitch."""
        _, tail = self.pitches(inceptors)
        if not self.multi:
            return derivs(self.ap, x, self.body_loads(loads), tail)
        return derivs_body(self.ap, x, self.body_loads(loads), float(np.sum(self.powers(loads))), tail)

    def powers(self, loads) -> np.ndarray:
        """Shaft power [W] of every rotor from its loads (``sense * N * Omega``)."""
        return np.array([pl.sense * float(f[5]) * pl.omega for f, pl in zip(loads, self.places, strict=True)])

    # ------------------------------------------------------------------ the compiled loop's view
    def channel_names(self) -> tuple:
        """The record names of the actuator channels (:meth:`actuator_channels`): ``<rotor>_theta0`` ...
        in the mixing's order of every rotor, then ``theta0_tail`` with a tail rotor."""
        names = []
        for pl in self.places:
            slug = "".join(c if c.isalnum() else "_" for c in pl.name.lower()).strip("_")
            names += [f"{slug}_{p}" for p in ROTOR_PITCHES]
        return tuple(names + (["theta0_tail"] if self.tail_row is not None else []))

    def actuator_channels(self):
        """The flight kernel's actuator channels (:class:`sim.controls.ActuatorChannels`): one per rotor
        pitch (rotor after rotor, theta0, theta1s, theta1c) and the tail collective, with the rotors' control
        ranges and actuator rates and the mixing as the kernel's normalised travel ``s = g0 + G u``:
        ``g0 = (offset - lo) / (hi - lo)``, ``G = M / (hi - lo)`` (so ``lo + s (hi - lo)`` is the mixing's
        pitch, held in range as :meth:`pitches`)."""
        from sim.controls import ActuatorChannels

        rows = [r for pl in self.places for r in pl.rows]
        lo = np.concatenate([pl.lo for pl in self.places])
        hi = np.concatenate([pl.hi for pl in self.places])
        rate = np.repeat(self.rates, 3)
        if self.tail_row is not None:
            rows.append(self.tail_row)
            lo = np.r_[lo, self.tail_range[0]]
            hi = np.r_[hi, self.tail_range[1]]
            rate = np.r_[rate, self.cfg.tail_rotor.collective_rate]
        span = hi - lo
        g0 = (self.offset[rows] - lo) / span
        G = self.matrix[rows] / span[:, None]
        return ActuatorChannels(self.channel_names(), lo, hi, rate, g0, G)

    def channel_pitches(self, inceptors) -> np.ndarray:
        """The pitches [rad] of :meth:`actuator_channels` for these inceptors (the actuators at rest)."""
        ps, tail = self.pitches(inceptors)
        return np.r_[np.concatenate(ps), [tail] if self.tail_row is not None else []]

    def rotor_specs(self) -> list:
        """The rotors for the flight kernel (:class:`sim.rotorset.RotorSpec`): every main rotor at its
        hub, shaft and sense with its three channels of :meth:`actuator_channels`, then the tail-rotor disc
        (its channel the last) when the aircraft has one."""
        from sim.rotorset import RotorSpec

        specs = [RotorSpec(pl.name, rot, pl.r.copy(), pl.S.copy(), pl.sense, (3 * i, 3 * i + 1, 3 * i + 2),
                           pl.omega)
                 for i, (pl, rot) in enumerate(zip(self.places, self.rotors, strict=True))]
        if self.tail_row is not None:
            tr = self.ap.tr
            specs.append(RotorSpec("tail rotor", "disc", np.array(tr.r, float), np.eye(3), int(tr.spin),
                                   (3 * len(self.places), -1, -1), float(tr.omega)))
        return specs

    def describe(self) -> str:
        return ", ".join(f"{pl.name} ({'anti' if pl.sense > 0 else ''}clockwise)" for pl in self.places)


def momentum_pitch_guess(cfg, speed: float, thrust_share: float) -> float:
    """Blade-element/momentum collective [rad] at r = 0 for the first rotor carrying ``thrust_share`` of
    the weight at airspeed ``speed`` [m/s] (a first guess for trim)."""
    mr = cfg.main_rotor
    R, om = mr.radius, mr.omega
    W = cfg.vehicle.mass * 9.80665 * thrust_share
    ct = W / (1.225 * math.pi * R * R * (om * R) ** 2)
    mu = speed / (om * R)
    lam_h = math.sqrt(ct / 2)
    lam = lam_h if mu < 0.05 else max(ct / (2 * math.sqrt(mu * mu + lam_h * lam_h)), 0.2 * lam_h)
    t75 = 6 * ct / (mr.solidity * 5.7) + 1.5 * lam * (1.0 if mu < 0.1 else 0.6)
    return t75 - 0.75 * mr.twist

"""The reduced-order (ROM) main rotor: a rotor database (``rotor_db``) behind the rotor contract.

Every frame (:meth:`RomRotor.step`):

1. flight parameters from the hub motion (velocity of the hub relative to the air in shaft axes, rotor
   speed Omega from the controls): in hub-wind axes ``mu = |v_xy| / (Omega R)`` and ``mu_z = -v_z /
   (Omega R)`` (positive down through the disc), and the wind azimuth ``beta = atan2(v_y, v_x)``;
2. the 9 inputs rotated into hub-wind axes (rotation by beta about the shaft: velocities and rates
   ``(a_x, a_y) -> (a_x cos b + a_y sin b, -a_x sin b + a_y cos b)``; cyclic pitch referred to the wind
   azimuth psi_w = psi + beta: ``theta1s_w = theta1s cos b + theta1c sin b``, ``theta1c_w = -theta1s
   sin b + theta1c cos b``) -- the isolated rotor is symmetric under a rotation about its shaft, so one
   database for the wind along +x serves every wind direction, and (mu, mu_z) are smooth through hover;
   below an in-plane speed of :data:`HOVER_SPEED` (1 m/s) the hover mode of ``sim.core.rom_step``: the
   azimuth is held and the database is queried at mu = 0, the in-plane velocity going through the
   identified hover dynamics;
3. the database query + exact state step (``rotor_db.query.query_and_step``) and the output
   (``rotor_db.query.output``): ``r' = A(p) r + B dx``, ``f = f0(p) + A0 dx + A1 dx' + A2 dx'' + C r``
   with ``dx = x - x0(p)`` (the trim reference follows the condition). Inputs are held over the step
   (as the full model does) and the loads returned are those at the end of the step;
4. the loads rotated back to shaft axes (X, Y, Z on the airframe [N], L, M, N [N m]).

All of it is one compiled call, :func:`sim.core.rom_step.rom_step` (this class wraps it; the flight
kernel steps it through the compiled rotor interface, ``sim.core.rotors``, on the arrays of
:meth:`RomRotor.frame_arrays`, the loop acting on its statuses with :meth:`RomRotor.frame_status`).

Input rates dx' (what the database was identified with, ``tools/buildjob.py``):

* velocities: ``acc - omega_b x vel - (0, 0, -g)`` from the HubMotion (specific force minus the transport
  term minus the database's trim specific force, 1 g along the shaft), i.e. the hub acceleration relative
  to the shaft frame minus the deviation of gravity from the shaft direction. In the build this is
  exactly the time derivative of the velocity perturbation; in flight it also carries the tilt of gravity
  in shaft axes and the load factor, so the blades' weight and inertia act as in the full model (which
  is driven by the specific force) and not as if gravity turned with the shaft;
* angular rates: the hub angular acceleration ``alpha`` (zero in the flight loop, which keeps the blades'
  rotational inertia in the rigid body, and zero in the build);
* blade pitches: backward differences of consecutive frames (zero on the first frame after a reset).

dx'' (only if the database has A2 terms): backward differences of dx'.

Scheduling (``param_time_constant`` tau [s], default 0): the database is queried at the flight
parameters p_s low-passed with time constant tau (first order, exact discretisation, started at the
current p after a reset), ``dx = x - x0(p_s)``. With tau = 0, p_s = p and the hub velocity perturbation
dx[u, w] is zero by construction (p is computed from that velocity): the rotor then answers a velocity
change only quasi-steadily, through f0(p) and the trim schedule x0(p). With tau > 0, fast velocity
changes (gusts, heave) go through the identified dynamics (inflow lag) and slow ones through the
schedule; at a steady condition both give the same loads.

Outside the envelope of the database the parameters are clamped (never extrapolated), a warning is
logged once per excursion, and :attr:`RomRotor.out_of_envelope` and the telemetry channel
``out_of_envelope`` are set; the channel ``rom_envelope`` says which limit (bits of
``sim.core.rom_step``: 0 mu, 1 mu_z, 8 air density, 9 thrust coefficient).

Out of the database's range, the thrust: the database was identified about its trims (thrust and hub
moments of the nominal-weight level-flight trims, provenance ``trim_schedule``), with small excitations.
:attr:`RomRotor.thrust_coefficient_range` is the quasi-steady C_T = T / (rho pi R^2 (Omega R)^2) it
covers: from the trims' lowest C_T at the build density to their highest carried over the density range
of the density correction (the same thrust at rho_lo: C_T rho_db / rho_lo; the ROM's trims at 2000 m
are checked against the full model's by ``helisim validate-db``), both widened by the thrust swing of
one excitation line of every input at the lowest line frequency (|H_Z,i(j w_min)| times the line
amplitude of input i, summed, the smallest over the trims). The C_T of every step, low-passed with time
constant 1 / w_min (slower thrust changes than the identification excited are a change of operating
point; faster ones, gusts and control inputs, are what it excited), is checked against that range: out
of it the loads are an extrapolation, nothing is clamped, and the step is flagged as above.

A database whose provenance names another aircraft, another rotor configuration, another ROM interface,
or a different version of the full model (the key of ``sim.rotor.model_version``, from what its code
computes) is refused with a message saying which and how to rebuild or, if the physics may be unchanged,
re-stamp it (``helisim db restamp FILE``).
Air density: the loads are scaled from the database's build density (provenance ``rho_kg_m3``) to the
hub motion's, the aerodynamic part only, and the database's density correction (the change of the
blades' Lock number on the steady loads and their pitch derivatives) is added (``sim.core.rom_step``,
item 7). Limitations: the database holds one rotor speed (that of its build); a change of it is only
seen through mu and mu_z; the density's effect on the rotor's dynamics (flap damping goes with the Lock
number) is only scaled.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import math
from pathlib import Path

import numpy as np

from rotor_db.model import N_RHO_IN, RHO_IN0
from rotor_db.query import STATUS_BAD_DT
from sim.conventions import G0
from sim.core.rom_step import (
    F_HAVE_CT,
    HOVER_SPEED,
    INFO_BETA,
    INFO_CT,
    INFO_CT_SLOW,
    INFO_MU,
    INFO_MU_Z,
    INFO_OMEGA,
    STATUS_BAD_OMEGA,
    STATUS_DENSITY_CLAMPED,
    STATUS_THRUST_OUT,
    rom_shaft_loads,
    rom_step,
    rom_step_state,
)
from sim.io.frame import Channel
from sim.rotor.contract import HUB_LOAD_NAMES, HubMotion, RotorControls

log = logging.getLogger("helisim.rom")

__all__ = [
    "RomRotor",
    "ROM_INTERFACE",
    "rotor_config_hash",
    "aeroelastic_model_version",
    "to_wind",
    "from_wind",
    "flight_parameters",
    "fly_history",
    "short_flight",
    "DatabaseMismatch",
    "DEFAULT_DATABASE",
]

ROM_INTERFACE = (
    "helisim-rom-1: parameters (mu, mu_z) in hub-wind axes; inputs u v w [m/s] p q r [rad/s] "
    "theta0 theta1s theta1c [rad] in hub-wind shaft axes; outputs X Y Z [N] L M N [N m] on the "
    "airframe at the hub in hub-wind shaft axes"
)
INPUT_NAMES = ("u", "v", "w", "p", "q", "r", "theta0", "theta1s", "theta1c")
OUTPUT_NAMES = HUB_LOAD_NAMES
DEFAULT_DATABASE = Path(__file__).resolve().parents[2] / "rotor_db" / "data" / "bo105_default.npz"
_ROOT = Path(__file__).resolve().parents[2]


DENSITY_RANGE_TOL = 1e-6
"""Relative widening of the density correction's range [rho_lo, rho_hi] on both sides (round-off)."""


_EXCITATION_KEYS = ("u_m_s", "v_m_s", "w_m_s", "p_deg_s", "q_deg_s", "r_deg_s", "theta0_deg", "theta1s_deg",
                    "theta1c_deg")
"""The build config's per-line excitation amplitudes of the 9 inputs (``[excitation]``, INPUT_NAMES order)."""


def _frequency_response(mats: dict, w: float) -> np.ndarray:
    """H(j w) (6, 9) of the database's model at one condition (Gori et al. 2014, Eq. 1):
    ``A2 s^2 + A1 s + A0 + C (s I - A)^-1 B`` at ``s = j w`` [rad/s]."""
    s = 1j * w
    n = mats["A"].shape[0]
    h = mats["A0"] + s * mats["A1"] + mats["C"] @ np.linalg.solve(s * np.eye(n) - mats["A"], mats["B"])
    if "A2" in mats:
        h = h + s * s * mats["A2"]
    return h


class DatabaseMismatch(ValueError):
    """The database does not belong to this aircraft / model version / ROM interface."""


def _canon(obj):
    if dataclasses.is_dataclass(obj):
        return {f.name: _canon(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, np.ndarray):
        return [_canon(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, float):
        return repr(obj)
    return obj


def rotor_config_hash(aircraft) -> str:
    """SHA-256 of what the rotor database depends on in an ``AircraftConfig``: its name, the main rotor,
    blade and airfoil sections, and the vehicle mass (the thrust target of the build)."""
    doc = {
        "name": aircraft.name,
        "main_rotor": _canon(aircraft.main_rotor),
        "blade": _canon(aircraft.blade),
        "airfoil": _canon(aircraft.airfoil),
        "mass": repr(float(aircraft.vehicle.mass)),
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def aeroelastic_model_version() -> str:
    """The full model's version key (``sim.rotor.model_version.model_version``: from the normalised
    syntax tree of its modules, not their bytes)."""
    from sim.rotor.model_version import model_version

    return model_version()


def flight_parameters(vel, omega: float, radius: float) -> tuple[float, float, float]:
    """(mu, mu_z, beta) of a hub velocity relative to the air ``vel`` (3,) [m/s] in shaft axes, rotor
    speed ``omega`` [rad/s] and radius [m]; beta [rad] = wind azimuth of the in-plane velocity (0 below
    :data:`HOVER_SPEED`, where mu = 0 too: the hover mode of ``sim.core.rom_step``)."""
    vr = omega * radius
    vx, vy, vz = float(vel[0]), float(vel[1]), float(vel[2])
    vxy = math.hypot(vx, vy)
    if vxy > HOVER_SPEED:
        return vxy / vr, -vz / vr, math.atan2(vy, vx)
    return 0.0, -vz / vr, 0.0


def to_wind(x: np.ndarray, beta: float, out: np.ndarray) -> np.ndarray:
    """The 9 inputs (u v w p q r theta0 theta1s theta1c) from shaft to hub-wind axes (see module doc)."""
    c, s = math.cos(beta), math.sin(beta)
    out[0] = c * x[0] + s * x[1]
    out[1] = -s * x[0] + c * x[1]
    out[2] = x[2]
    out[3] = c * x[3] + s * x[4]
    out[4] = -s * x[3] + c * x[4]
    out[5] = x[5]
    out[6] = x[6]
    out[7] = c * x[7] + s * x[8]
    out[8] = -s * x[7] + c * x[8]
    return out


def from_wind(f: np.ndarray, beta: float, out: np.ndarray) -> np.ndarray:
    """Hub loads (X Y Z L M N) from hub-wind to shaft axes."""
    c, s = math.cos(beta), math.sin(beta)
    out[0] = c * f[0] - s * f[1]
    out[1] = s * f[0] + c * f[1]
    out[2] = f[2]
    out[3] = c * f[3] - s * f[4]
    out[4] = s * f[3] + c * f[4]
    out[5] = f[5]
    return out


class RomRotor:
    """The ROM rotor (see the module docstring).

    Parameters
    ----------
    database : path to a rotor database file (default: ``rotor_db/data/bo105_default.npz``) or a
        loaded ``RotorDatabase``.
    config : the ``AircraftConfig`` flown (default: the shipped Bo-105) -- checked against the provenance.
    check_model_version : refuse a database built from other sources of the full model (default True).
    param_time_constant : tau [s] of the low-pass on the scheduling parameters (module doc; 0 = none).
    """

    def __init__(self, database=None, config=None, check_model_version: bool = True,
                 param_time_constant: float = 0.0):
        from rotor_db.query import make_query
        from rotor_db.store import RotorDatabase
        from sim.config.aircraft import load_aircraft

        if config is None or isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
            config = load_aircraft(config)
        self.config = config
        if database is None:
            database = DEFAULT_DATABASE
        if isinstance(database, RotorDatabase):
            db, where = database, "the given database"
        else:
            if not Path(database).exists():
                raise FileNotFoundError(
                    f"{database}: no rotor database; build one with "
                    f"`helisim build-db rotor_db/data/bo105_default.toml` (or bo105_ci.toml for a coarse one)"
                )
            db, where = RotorDatabase.load(database), str(database)
        self._check(db, where, check_model_version)
        tau = float(param_time_constant)
        if not (math.isfinite(tau) and tau >= 0.0):
            raise ValueError(
                f"RomRotor: param_time_constant must be finite and >= 0 s, got {param_time_constant!r}")
        self.param_time_constant = tau
        self.db = db
        self.where = where
        self._m, self._w = make_query(db)
        st = db.structure
        self.n_states = int(st.n_states)
        self.radius = float(config.main_rotor.radius)
        self.omega_design = float(config.main_rotor.omega)
        self.envelope = db.envelope.copy()
        self.param_names = tuple(db.param_names)
        self.has_a2 = bool(st.terms[2])
        # the state and work arrays of the compiled step (sim/core/rom_step.py)
        from sim.airframe import blade_mass_properties

        self.rho_db = float((db.provenance or {}).get("rho_kg_m3") or 0.0)
        self.blade_mass = float(blade_mass_properties(config).mass)
        self.density_range = self._density_range(db)
        self.thrust_coefficient_range, self.thrust_time_constant = self._thrust_coefficient_range(db)
        self._s = rom_step_state(self.n_states, self.omega_design, self.rho_db, self.blade_mass,
                                 self.density_range, self.thrust_coefficient_range,
                                 self.thrust_time_constant)
        self.r = self._s.r
        self._xs = np.zeros(9)
        self._hm = np.zeros(14)
        self._loads = np.zeros(6)
        self.out_of_envelope = False
        self.status = 0
        self.excursions = 0
        self.rho = float("nan")  # the air density of the last flagged step [kg/m^3]

    def _density_range(self, db) -> tuple:
        """[rho_lo, rho_hi] [kg/m^3] where the database's density correction was measured: from its second
        density (the build config's ``[density] ratio``) to its build density; (0, inf) when it has no
        correction (the scaling alone, valid at any density)."""
        co = db.coefs
        if self.rho_db <= 0.0 or not (np.any(co.f0_rho) or np.any(co.A0_rho)):
            return (0.0, math.inf)
        from rotor_db.model import DENSITY_RATIO_DEFAULT

        bc = ((db.provenance or {}).get("build_config") or {}).get("contents") or {}
        ratio = float((bc.get("density") or {}).get("ratio", DENSITY_RATIO_DEFAULT))
        # widened by a millionth: the ISA sea-level density of sim.core.atmosphere is 1.225000018, above a
        # build density of 1.225 by round-off, and must not flag every sea-level flight
        tol = DENSITY_RANGE_TOL
        return (ratio * self.rho_db * (1.0 - tol), self.rho_db * (1.0 + tol))

    def _thrust_coefficient_range(self, db) -> tuple:
        """([C_T lo, C_T hi], tau [s]): the quasi-steady thrust coefficient the database was identified
        about (module docstring, "Out of the database's range"); ((-inf, inf), 0) for a database without a
        trim schedule (nothing to check against)."""
        prov = db.provenance or {}
        thrust = (prov.get("trim_schedule") or {}).get("thrust_N")
        if self.rho_db <= 0.0 or not thrust:
            return (-math.inf, math.inf), 0.0
        vr = self.omega_design * self.radius
        scale = self.rho_db * math.pi * self.radius**2 * vr * vr  # [N] per unit C_T at the build density
        # the trims' aerodynamic thrust: the hub force of the schedule plus the blades' weight (1 g trims)
        ct_trim = (np.asarray(thrust, dtype=float) + self.blade_mass * G0) / scale
        ex = ((prov.get("build_config") or {}).get("contents") or {}).get("excitation") or {}
        w_min = float(ex.get("f_min_rad_s") or 0.0)
        margin = 0.0
        if w_min > 0.0:
            # one line of every input at the lowest excitation frequency: the thrust swing the identification
            # applied about each trim on its slowest line (the smallest over the trims of the schedule)
            a = np.array([float(ex.get(k, 0.0)) for k in _EXCITATION_KEYS])
            a[3:] *= math.pi / 180.0
            sched = prov["trim_schedule"]
            mu = np.asarray(sched.get("mu") or [0.0], dtype=float)
            mu_z = np.asarray(sched.get("mu_z") or np.zeros(len(mu)), dtype=float)
            pts = np.clip(np.column_stack([mu, mu_z]), self.envelope[:, 0], self.envelope[:, 1])
            margin = min(float(np.abs(_frequency_response(db.matrices(p), w_min)[2]) @ a)
                         for p in pts) / scale
        rho_lo = self.density_range[0] if 0.0 < self.density_range[0] < self.rho_db else self.rho_db
        lo = float(ct_trim.min()) - margin
        hi = float(ct_trim.max()) * self.rho_db / rho_lo + margin
        return (lo, hi), (1.0 / w_min if w_min > 0.0 else 0.0)

    # ------------------------------------------------------------------ checks
    def _check(self, db, where, check_model_version):
        prov = db.provenance or {}
        rebuild = "rebuild it with `helisim build-db rotor_db/data/bo105_default.toml`"
        if prov.get("rom_interface") != ROM_INTERFACE:
            raise DatabaseMismatch(
                f"{where}: not a helisim ROM rotor database for this code (provenance rom_interface is "
                f"{str(prov.get('rom_interface'))[:40]!r}..., expected {ROM_INTERFACE[:40]!r}...); {rebuild}"
            )
        if (
            tuple(db.input_names) != INPUT_NAMES
            or tuple(db.output_names) != OUTPUT_NAMES
            or tuple(db.param_names) != ("mu", "mu_z")
        ):
            raise DatabaseMismatch(
                f"{where}: inputs {db.input_names} / outputs {db.output_names} / parameters "
                f"{db.param_names} are not those of the ROM rotor; {rebuild}"
            )
        ac = prov.get("aircraft", {})
        if ac.get("name") != self.config.name:
            raise DatabaseMismatch(
                f"{where}: database built for aircraft {ac.get('name')!r}, but the aircraft "
                f"flown is {self.config.name!r} ({self.config.path})"
            )
        h = rotor_config_hash(self.config)
        if ac.get("rotor_config_sha256") != h:
            raise DatabaseMismatch(
                f"{where}: database built for another rotor configuration of {self.config.name} "
                f"(rotor config hash {str(ac.get('rotor_config_sha256'))[:12]}..., {self.config.path} gives "
                f"{h[:12]}...: the "
                f"[main_rotor], [blade], [airfoil] sections or the mass differ); {rebuild}"
            )
        if check_model_version:
            mv = aeroelastic_model_version()
            if prov.get("model_version") != mv:
                from sim.rotor.model_version import MODEL_SOURCES

                raise DatabaseMismatch(
                    f"{where}: stale database: built from full-model version "
                    f"{prov.get('model_version')!r}, the current model is {mv!r} (its code changed: "
                    f"{', '.join(MODEL_SOURCES)}); if its physics is unchanged, `helisim db restamp "
                    f"{where}` checks that with the numerical fingerprint and re-stamps it, else {rebuild}; "
                    f"or pass check_model_version=False to fly it anyway"
                )

    # ------------------------------------------------------------------ contract
    def reset(self, trim_state=None) -> None:
        """States to zero (``None``), to a given state vector (n_states,), or to the steady state of a
        ``(HubMotion, RotorControls)`` pair."""
        self._s.flags[:] = 0
        self._s.azimuth[0], self._s.azimuth[1] = 1.0, 0.0
        self._s.xd[:] = 0.0
        self._s.xdd[:] = 0.0
        self._loads[:] = 0.0
        self.out_of_envelope = False
        if trim_state is None:
            self.r[:] = 0.0
            return
        if isinstance(trim_state, tuple) and len(trim_state) == 2 and isinstance(trim_state[0], HubMotion):
            hub, controls = trim_state
            loads, self.r[:] = self._steady(hub, controls)
            # the low-passed thrust coefficient starts at the steady one (sim.core.rom_step, item 8)
            vr = float(controls.omega) * self.radius
            den = float(hub.rho) * math.pi * self.radius**2 * vr * vr
            if den > 0.0:
                ct = (-loads[2] - self.blade_mass * float(hub.acc[2])) / den
                self._s.info[INFO_CT] = self._s.info[INFO_CT_SLOW] = ct
                self._s.flags[F_HAVE_CT] = 1
            return
        r = np.asarray(trim_state, dtype=float)
        if r.shape != (self.n_states,) or not np.all(np.isfinite(r)):
            raise ValueError(
                f"RomRotor.reset: state must be {self.n_states} finite values, got shape {r.shape}"
            )
        self.r[:] = r

    def _inputs(self, hub: HubMotion, controls: RotorControls):
        om = float(controls.omega)
        if not (math.isfinite(om) and om > 0.0):
            raise ValueError(f"RomRotor: rotor speed controls.omega = {om!r} rad/s must be finite and > 0")
        mu, mu_z, beta = flight_parameters(hub.vel, om, self.radius)
        xs = self._xs
        xs[0:3] = hub.vel
        xs[3:6] = hub.omega_b
        xs[6] = controls.theta0
        xs[7] = controls.theta1s
        xs[8] = controls.theta1c
        if not np.all(np.isfinite(xs)):
            raise ValueError(f"RomRotor: non-finite hub motion or controls: {xs}")
        return mu, mu_z, beta, om

    def step(self, hub: HubMotion, controls: RotorControls, dt: float) -> np.ndarray:
        """Advance the ROM states by ``dt`` [s] with the inputs held; returns the hub loads (6,) on the
        airframe in shaft axes at the end of the step. One compiled call
        (:func:`sim.core.rom_step.rom_step`)."""
        hm = self._hm
        hm[0:3] = hub.vel
        hm[3:6] = hub.omega_b
        hm[6:9] = hub.acc
        hm[9:12] = hub.alpha
        hm[12] = hub.rho
        hm[13] = hub.a
        st = rom_step(self._m, self._w, self._s, hm, float(controls.theta0), float(controls.theta1s),
                      float(controls.theta1c), float(controls.omega), float(dt), self.radius,
                      self.param_time_constant, self.has_a2, self._loads)
        if st != 0 or self.out_of_envelope:
            self.frame_status(st, hm, controls, dt)
        return self._loads.copy()

    def frame_arrays(self) -> tuple:
        """What the flight kernel needs to step this rotor inside it (``sim.core.rotors.RomEntry``):
        ``(m, w, s, radius, tau, has_a2, loads)`` -- the query model and work, the :class:`RomStepState`,
        the radius [m], the scheduling time constant [s], the A2 flag and the loads array (6,) the step
        writes (this rotor's :attr:`loads`). After each compiled step call :meth:`frame_status` when the
        status is not 0 or :attr:`out_of_envelope` is set."""
        return (self._m, self._w, self._s, self.radius, self.param_time_constant, self.has_a2, self._loads)

    def frame_status(self, status: int, hm, controls, dt: float) -> None:
        """Act on the status of a compiled step (:func:`sim.core.rom_step.rom_step`) with the hub motion
        ``hm`` (14,) and the ``controls`` (theta0, theta1s, theta1c, omega) it was given: a clear
        ``ValueError`` for an error, the out-of-envelope flag, warning and count otherwise."""
        if status < 0:
            om = controls[3]
            if status == STATUS_BAD_DT:
                raise ValueError(f"RomRotor.step: dt must be positive, got {dt!r} s")
            if status == STATUS_BAD_OMEGA:
                raise ValueError(
                    f"RomRotor: rotor speed controls.omega = {om!r} rad/s must be finite and > 0"
                )
            from rotor_db.query import status_message

            vel, rates = tuple(float(v) for v in hm[0:3]), tuple(float(v) for v in hm[3:6])
            mu, mu_z, _ = flight_parameters(vel, om, self.radius)
            raise ValueError(
                f"RomRotor.step: {status_message(status, self.param_names)} (mu = {mu!r}, mu_z = {mu_z!r}, "
                f"hub velocity {vel}, rates {rates}, controls {tuple(float(c) for c in controls)})"
            )
        i = self._s.info
        self.rho = float(hm[12])
        self._flag(status, float(i[INFO_MU]), float(i[INFO_MU_Z]))

    @property
    def mu(self) -> float:
        """In-plane advance ratio of the last step (hub-wind axes) [-]."""
        return float(self._s.info[INFO_MU])

    @property
    def mu_z(self) -> float:
        """Axial velocity ratio of the last step, positive down through the disc [-]."""
        return float(self._s.info[INFO_MU_Z])

    @property
    def ct(self) -> float:
        """Thrust coefficient of the last step (aerodynamic thrust along the shaft, ``sim.core.rom_step``
        item 8) [-]."""
        return float(self._s.info[INFO_CT])

    @property
    def ct_slow(self) -> float:
        """The thrust coefficient low-passed over :attr:`thrust_time_constant` (what is checked against
        :attr:`thrust_coefficient_range`) [-]."""
        return float(self._s.info[INFO_CT_SLOW])

    @property
    def beta(self) -> float:
        """Wind azimuth of the last step [rad]."""
        return float(self._s.info[INFO_BETA])

    @property
    def _omega(self) -> float:
        return float(self._s.info[INFO_OMEGA])

    def _flag(self, status: int, mu: float, mu_z: float) -> None:
        self.status = int(status)
        out = status > 0
        if out and not self.out_of_envelope:
            self.excursions += 1
            lo, hi = self.envelope[:, 0], self.envelope[:, 1]
            if status & ~(STATUS_DENSITY_CLAMPED | STATUS_THRUST_OUT):
                log.warning(
                    "ROM rotor: flight condition mu = %.4f, mu_z = %.4f outside the database envelope "
                    "mu [%.4f, %.4f], mu_z [%.4f, %.4f] of %s: clamped to the envelope (flag "
                    "out_of_envelope set until back inside)",
                    mu,
                    mu_z,
                    lo[0],
                    hi[0],
                    lo[1],
                    hi[1],
                    self.where,
                )
            if status & STATUS_DENSITY_CLAMPED:
                log.warning(
                    "ROM rotor: air density %.4f kg/m^3 outside the range [%.4f, %.4f] kg/m^3 where the "
                    "density correction of %s was measured: the correction is held at the nearer end, the "
                    "density scaling goes on (flag out_of_envelope set until back inside)",
                    self.rho,
                    self.density_range[0],
                    self.density_range[1],
                    self.where,
                )
            if status & STATUS_THRUST_OUT:
                log.warning(
                    "ROM rotor: thrust coefficient %.5f (low-passed over %.1f s) outside the range "
                    "[%.5f, %.5f] the database %s was identified about (its trims over its density range): "
                    "the loads are an extrapolation (flag out_of_envelope set until back inside)",
                    self.ct_slow,
                    self.thrust_time_constant,
                    self.thrust_coefficient_range[0],
                    self.thrust_coefficient_range[1],
                    self.where,
                )
        elif not out and self.out_of_envelope:
            log.info("ROM rotor: back inside the database envelope (mu = %.4f, mu_z = %.4f)", mu, mu_z)
        self.out_of_envelope = out

    def _shaft_loads(self, fw, mats, dx, beta, rho, acc) -> np.ndarray:
        """Loads ``fw`` (6,) in hub-wind axes at the database's density to shaft axes at wind azimuth
        ``beta``, air density ``rho`` and specific force ``acc`` (shaft axes), with the density scaling and
        the database's density correction at the matrices ``mats`` and input deviation ``dx`` (9,): the
        compiled step's own transform (``sim.core.rom_step``, items 6 and 7), so the steady state and
        the linear model use the same numbers as the flight."""
        hm = np.zeros(14)
        hm[6:9] = acc
        hm[12] = rho
        g = mats["f0_rho"] + mats["A0_rho"] @ np.asarray(dx, float)[RHO_IN0:RHO_IN0 + N_RHO_IN]
        out = np.zeros(6)
        rom_shaft_loads(np.asarray(fw, float), g, math.cos(beta), math.sin(beta), hm, self._s.consts, out)
        return out

    def input_rates(self, hub: HubMotion) -> np.ndarray:
        """The hub-motion part of dx' (9,) in shaft axes at a hub motion (module doc): velocities
        ``acc - omega_b x vel - (0, 0, -g)``, rates ``alpha``, pitches 0."""
        e = np.asarray(hub.acc, float) - np.cross(hub.omega_b, hub.vel) - np.array([0.0, 0.0, -G0])
        return np.r_[e, np.asarray(hub.alpha, float), 0.0, 0.0, 0.0]

    def _steady(self, hub: HubMotion, controls: RotorControls):
        """(loads in shaft axes, steady ROM state) at constant inputs: r = -A^-1 B dx; the velocity-rate
        terms A1 dx' stay (a steady hub motion in a tilted attitude or a turn has dx' != 0: blade weight
        and inertia, module doc)."""
        mu, mu_z, beta, om = self._inputs(hub, controls)
        mats = self.db.matrices(np.array([mu, mu_z]))
        x = to_wind(self._xs, beta, np.zeros(9))
        dx = x - mats["x0"]
        xd = to_wind(self.input_rates(hub), beta, np.zeros(9))
        r = -np.linalg.solve(mats["A"], mats["B"] @ dx)
        fw = mats["f0"] + mats["A0"] @ dx + mats["A1"] @ xd + mats["C"] @ r
        return self._shaft_loads(fw, mats, dx, beta, hub.rho, hub.acc), r

    def periodic_mean(self, hub: HubMotion, controls: RotorControls, tol: float | None = None,
                      per_tol: float | None = None) -> np.ndarray:
        """Mean hub loads (6,) at a steady condition: the ROM's steady state ``f0 + (A0 - C A^-1 B) dx``
        (exact: the tolerances of the time-marching rotor's version are accepted and not needed)."""
        return self._steady(hub, controls)[0]

    @property
    def loads(self) -> np.ndarray:
        return self._loads.copy()

    @property
    def loads_mean(self) -> np.ndarray:
        """(6,) the hub loads averaged over the last step (shaft axes, as :attr:`loads`): what the flight
        loop holds on the airframe over the frame (``sim.core.rotors``; ``sim.core.rom_step``, item 6)."""
        return self._s.loads_mean.copy()

    @property
    def torque(self) -> float:
        return float(self._loads[5])

    @property
    def power(self) -> float:
        return float(self._loads[5] * self._omega)

    @property
    def state_channels(self) -> tuple:
        ch = [
            Channel("rom_mu", "-", "ROM flight parameter: in-plane advance ratio (hub-wind axes)"),
            Channel(
                "rom_mu_z", "-", "ROM flight parameter: axial velocity ratio, positive down through the disc"
            ),
            Channel("rom_wind_azimuth", "rad", "azimuth of the in-plane wind in shaft axes"),
            Channel(
                "out_of_envelope",
                "-",
                "1 when the flight condition is outside the database envelope (clamped)",
            ),
            Channel("rom_envelope", "-", "why out of the envelope: bit 0 mu, bit 1 mu_z (clamped), bit 8 air "
                                         "density, bit 9 thrust coefficient (sim.core.rom_step)"),
            Channel("rom_ct", "-", "thrust coefficient T / (rho pi R^2 (Omega R)^2), aerodynamic thrust"),
            Channel("rom_ct_slow", "-", "thrust coefficient low-passed (what the envelope check uses)"),
        ]
        ch += [
            Channel(f"rom_r{k}", "-", f"ROM state {k} (units of the database)") for k in range(self.n_states)
        ]
        return tuple(ch)

    def state_values(self) -> np.ndarray:
        return np.concatenate(([self.mu, self.mu_z, self.beta, 1.0 if self.out_of_envelope else 0.0,
                                float(self.status if self.out_of_envelope else 0), self.ct, self.ct_slow],
                               self.r))

    @property
    def hub_load_names(self):
        return HUB_LOAD_NAMES

    # ------------------------------------------------------------------ linear model (sim.linearize)
    def _rates_loads(self, z, h, c, beta_hold, rho=1.225, c_rate=None):
        """Continuous-time ROM at state ``z`` = [r, p_s (if tau > 0)], hub motion ``h`` (12: vel, omega_b,
        acc, alpha, shaft axes), pitches ``c`` (3) and pitch rates ``c_rate`` (3, shaft axes; default 0);
        the wind azimuth follows the velocity as in :meth:`step` (hover mode below HOVER_SPEED: azimuth
        ``beta_hold``, mu = 0): (z', loads (6,))."""
        n = self.n_states
        vel, om, acc, al = h[0:3], h[3:6], h[6:9], h[9:12]
        mu, mu_z, beta = flight_parameters(vel, self.omega_design, self.radius)
        if mu == 0.0:  # hover mode: the frame is held
            beta = beta_hold
        tau = self.param_time_constant
        ps = z[n:n + 2] if tau > 0.0 else np.array([mu, mu_z])
        m = self.db.matrices(np.clip(ps, self.envelope[:, 0], self.envelope[:, 1]))
        x = to_wind(np.r_[vel, om, c], beta, np.zeros(9))
        dx = x - m["x0"]
        hub = HubMotion(vel, om, acc, al, rho, 340.294)
        xd_s = self.input_rates(hub)
        if c_rate is not None:
            xd_s[6:9] = c_rate
        xd = to_wind(xd_s, beta, np.zeros(9))
        r = z[:n]
        zd = m["A"] @ r + m["B"] @ dx
        if tau > 0.0:
            zd = np.r_[zd, (np.array([mu, mu_z]) - ps) / tau]
        fw = m["f0"] + m["A0"] @ dx + m["A1"] @ xd + m["C"] @ r
        return zd, self._shaft_loads(fw, m, dx, beta, rho, acc)

    @property
    def linear_state_names(self) -> list:
        names = [f"rom_r{k}" for k in range(self.n_states)]
        return names + (["rom_mu_s", "rom_mu_z_s"] if self.param_time_constant > 0.0 else [])

    def linear_model(self, hub: HubMotion, controls: RotorControls, step_scale: float = 1.0):
        """Linear state model of the ROM about a steady condition, for :mod:`sim.linearize`:
        ``z' = A z + B [h; c]``, ``dloads = C z + D [h; c]`` with ``h`` the 12 hub-motion components
        (shaft-axes velocity, angular velocity, specific force, angular acceleration) and ``c`` the 3 blade
        pitches; z = the ROM states (and the 2 low-passed scheduling parameters when tau > 0).

        Central differences of the ROM's own equations (the A1 terms on the velocity and rate rates are
        functions of the specific force and the angular acceleration, so they are part of D; the blade
        pitches' rate terms are not representable in this form: :meth:`control_rate_feedthrough`), with the
        wind azimuth
        following the perturbed velocity as in :meth:`step`; about hover (in-plane speed below
        HOVER_SPEED) the ROM's hover mode is linear in the in-plane velocity, so the model is the
        identified hover dynamics. ``step_scale`` scales the difference steps of the hub motion and the
        pitches (the convergence check of :mod:`sim.linearize` halves them)."""
        if not (math.isfinite(step_scale) and step_scale > 0.0):
            raise ValueError(f"RomRotor.linear_model: step_scale must be > 0, got {step_scale!r}")
        mu, mu_z, beta, _ = self._inputs(hub, controls)
        rho = float(hub.rho)
        h0 = np.r_[hub.vel, hub.omega_b, hub.acc, hub.alpha].astype(float)
        c0 = np.array([controls.theta0, controls.theta1s, controls.theta1c], float)
        n = self.n_states
        tau = self.param_time_constant
        nz = n + (2 if tau > 0.0 else 0)
        z0 = np.zeros(nz)
        z0[:n] = self._steady(hub, controls)[1]
        if tau > 0.0:
            z0[n:] = (mu, mu_z)
        steps_h = np.r_[[0.05] * 3, [1e-3] * 3, [0.02] * 3, [1e-3] * 3]
        hover = math.hypot(h0[0], h0[1]) <= HOVER_SPEED
        if not hover:  # keep the in-plane steps out of the hover mode
            steps_h[0:2] = min(0.05, 0.5 * (math.hypot(h0[0], h0[1]) - HOVER_SPEED))
        steps_c = np.full(3, 1e-4 * step_scale)
        steps_h = steps_h * step_scale
        A = np.zeros((nz, nz))
        Cm = np.zeros((6, nz))
        B = np.zeros((nz, 15))
        D = np.zeros((6, 15))
        for k in range(nz):
            d = 1.0 if k < n else 1e-4  # linear in r: unit step is exact
            zp, zm = z0.copy(), z0.copy()
            zp[k] += d
            zm[k] -= d
            ap_, fp = self._rates_loads(zp, h0, c0, beta, rho)
            am, fm = self._rates_loads(zm, h0, c0, beta, rho)
            A[:, k] = (ap_ - am) / (2 * d)
            Cm[:, k] = (fp - fm) / (2 * d)
        for k in range(15):
            hp, hm, cp, cm = h0.copy(), h0.copy(), c0.copy(), c0.copy()
            if k < 12:
                d = steps_h[k]
                hp[k] += d
                hm[k] -= d
            else:
                d = steps_c[k - 12]
                cp[k - 12] += d
                cm[k - 12] -= d
            ap_, fp = self._rates_loads(z0, hp, cp, beta, rho)
            am, fm = self._rates_loads(z0, hm, cm, beta, rho)
            B[:, k] = (ap_ - am) / (2 * d)
            D[:, k] = (fp - fm) / (2 * d)
        return A, B, Cm, D

    def control_rate_feedthrough(self, hub: HubMotion, controls: RotorControls) -> np.ndarray:
        """(6, 3) derivative of the hub loads (shaft axes) with respect to the blade-pitch rates
        (dtheta0/dt, dtheta1s/dt, dtheta1c/dt) [N s/rad, N m s/rad] about a steady condition: the
        database's A1 terms on the pitch inputs, which :meth:`linear_model` cannot hold (a load
        proportional to an input rate is not a state-space term). :mod:`sim.linearize` absorbs it by the
        change of state ``x' = x - G u`` (a feedthrough of the inputs). The loads are linear in the rates,
        so a unit difference is exact."""
        mu, mu_z, beta, _ = self._inputs(hub, controls)
        h0 = np.r_[hub.vel, hub.omega_b, hub.acc, hub.alpha].astype(float)
        c0 = np.array([controls.theta0, controls.theta1s, controls.theta1c], float)
        n = self.n_states
        z0 = np.zeros(n + (2 if self.param_time_constant > 0.0 else 0))
        z0[:n] = self._steady(hub, controls)[1]
        if self.param_time_constant > 0.0:
            z0[n:] = (mu, mu_z)
        rho = float(hub.rho)
        E = np.zeros((6, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1.0
            E[:, k] = 0.5 * (self._rates_loads(z0, h0, c0, beta, rho, e)[1]
                             - self._rates_loads(z0, h0, c0, beta, rho, -e)[1])
        return E

    def trim_controls(self, mu: float, mu_z: float) -> RotorControls:
        """The trim controls x0(p) of the database at (mu, mu_z) (wind along +x), design rotor speed."""
        x0 = self.db.matrices(np.array([mu, mu_z]))["x0"]
        return RotorControls(float(x0[6]), float(x0[7]), float(x0[8]), self.omega_design)


def fly_history(rotor, hubs, controls, dt: float) -> dict:
    """Step ``rotor`` through the sequences ``hubs`` (HubMotion) and ``controls`` (RotorControls) with
    step ``dt`` [s]; returns ``t`` (n,), ``loads`` (n, 6) and ``out_of_envelope`` (n,) bool."""
    n = len(hubs)
    loads = np.empty((n, 6))
    flag = np.zeros(n, dtype=bool)
    for k in range(n):
        loads[k] = rotor.step(hubs[k], controls[k], dt)
        flag[k] = bool(getattr(rotor, "out_of_envelope", False))
    return {"t": (np.arange(n) + 1) * dt, "loads": loads, "out_of_envelope": flag}


def short_flight(rotor: RomRotor, duration: float = 2.0, dt: float = 0.005, speed_max: float | None = None):
    """A short hover -> forward-flight history with the ROM rotor: hover at the database trim for the
    first quarter, then the hub accelerates at constant rate to ``speed_max`` (default: 80% of the
    envelope's mu) with the shaft level, controls following the database trim schedule plus a small
    lateral-cyclic doublet; 1 g specific force. Returns :func:`fly_history`'s dict plus ``mu``."""
    from sim.conventions import G0

    omega_r = rotor.omega_design * rotor.radius
    mu_hi = float(rotor.envelope[0, 1])
    vmax = 0.8 * mu_hi * omega_r if speed_max is None else float(speed_max)
    mz = float(np.clip(0.0, rotor.envelope[1, 0], rotor.envelope[1, 1]))
    n = int(round(duration / dt))
    t = (np.arange(n) + 1) * dt
    t_acc = 0.25 * duration
    acc_x = vmax / (duration - t_acc)
    hubs, ctrls, mus = [], [], []
    for tk in t:
        V = 0.0 if tk < t_acc else acc_x * (tk - t_acc)
        ax = 0.0 if tk < t_acc else acc_x
        hubs.append(
            HubMotion(
                vel=np.array([V, 0.0, -mz * omega_r]),
                omega_b=np.zeros(3),
                acc=np.array([ax, 0.0, -G0]),
                alpha=np.zeros(3),
                rho=1.225,
                a=340.294,
            )
        )
        c = rotor.trim_controls(V / omega_r, mz)
        d = math.radians(0.5) * (
            1.0
            if 0.4 * duration < tk < 0.5 * duration
            else -1.0
            if 0.5 * duration <= tk < 0.6 * duration
            else 0.0
        )
        ctrls.append(c._replace(theta1c=c.theta1c + d))
        mus.append(V / omega_r)
    rotor.reset()
    out = fly_history(rotor, hubs, ctrls, dt)
    out["mu"] = np.array(mus)
    return out

"""Vehicle trim: controls and attitude for a steady flight condition.

For a flight condition (airspeed, climb rate or flight-path angle, turn rate, sideslip, altitude) the
unknowns

    x = [theta0, theta1s, theta1c, theta0_tail, phi, theta, dpsi, lambda_tail]

(main-rotor collective at r = 0 and cyclics, tail-rotor collective, roll and pitch attitude, heading of
the nose relative to the track, tail-rotor inflow) are found so that every derivative of the airframe
state vanishes except the position (and, in a turn, the heading): du/dt = dv/dt = dw/dt = dp/dt = dq/dt
= dr/dt = 0 and the tail-rotor inflow is steady. In hover the heading relative to the track is free:
it is fixed and the sideslip equation dropped.

The main rotor enters through the rotor contract's ``periodic_mean`` (the mean hub loads over one
revolution of its periodic steady state at the hub motion of the condition), so the full aeroelastic
model and the ROM trim the same way. Newton with a finite-difference Jacobian and Broyden updates, a
Levenberg–Marquardt fallback (``sim.solvers``), and a clear :class:`TrimFailure` when no trim exists.

Residual normalisation (the ``residual`` reported and the 1e-6 tolerance): translational accelerations
/ g, angular accelerations * R / g (R = main-rotor radius), the sideslip equation in rad, the tail-rotor
inflow rate / Omega_tail.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass

import numpy as np

from sim.airframe import airframe_params, derivs, hub_motion
from sim.conventions import FPM, G0, KT, euler_to_quat
from sim.core import state as S
from sim.core.tail_rotor import steady_inflow as tail_steady_inflow
from sim.rotor.contract import RotorControls
from sim.solvers import newton_solve

__all__ = ["FlightCondition", "VehicleTrim", "TrimFailure", "trim_vehicle", "trim_state_vector",
           "trim_residuals", "solve_trim", "periodic_kwargs", "unconverged"]


class TrimFailure(ValueError):
    """No trim was found for the condition (the message says which condition, the residual reached and
    which controls sit at their limits)."""


@dataclass(frozen=True)
class FlightCondition:
    """A steady flight condition (SI, radians).

    Parameters
    ----------
    speed : airspeed [m/s] (no wind: equal to the ground speed).
    climb_rate : rate of climb [m/s] (positive up); ignored when ``flight_path_angle`` is given.
    flight_path_angle : optional flight-path angle [rad] (positive climbing).
    turn_rate : rate of turn about the vertical [rad/s] (positive to the right).
    sideslip : angle of sideslip [rad] (positive: wind from the right).
    altitude : pressure altitude [m] (ISA).
    heading : track angle [rad].
    """

    speed: float
    climb_rate: float = 0.0
    flight_path_angle: float | None = None
    turn_rate: float = 0.0
    sideslip: float = 0.0
    altitude: float = 0.0
    heading: float = 0.0

    def __post_init__(self):
        for name in ("speed", "climb_rate", "turn_rate", "sideslip", "altitude", "heading"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"flight condition {name} = {v!r} is not a finite number")
        if self.speed < 0:
            raise ValueError(f"flight condition speed = {self.speed} m/s must be >= 0")
        if self.flight_path_angle is None and abs(self.climb_rate) > max(self.speed, 1e-9) and self.speed > 0:
            raise ValueError(f"climb rate {self.climb_rate} m/s exceeds the airspeed {self.speed} m/s")
        if abs(self.sideslip) >= math.pi / 2:
            raise ValueError(
                f"flight condition sideslip = {math.degrees(self.sideslip):.1f} deg is out of range")

    @classmethod
    def from_user(cls, speed_kn: float = 0.0, climb_fpm: float = 0.0, turn_rate_deg_s: float = 0.0,
                  sideslip_deg: float = 0.0, altitude_m: float = 0.0, heading_deg: float = 0.0,
                  flight_path_deg: float | None = None) -> FlightCondition:
        """From user units (knots, ft/min, deg/s, deg, m)."""
        return cls(speed=speed_kn * KT, climb_rate=climb_fpm * FPM,
                   flight_path_angle=None if flight_path_deg is None else math.radians(flight_path_deg),
                   turn_rate=math.radians(turn_rate_deg_s), sideslip=math.radians(sideslip_deg),
                   altitude=altitude_m, heading=math.radians(heading_deg))

    @property
    def gamma(self) -> float:
        """Flight-path angle [rad]."""
        if self.flight_path_angle is not None:
            return float(self.flight_path_angle)
        if self.speed <= 1e-9:
            return math.copysign(math.pi / 2, self.climb_rate) if self.climb_rate else 0.0
        return math.asin(max(-1.0, min(1.0, self.climb_rate / self.speed)))

    def velocity_ned(self) -> np.ndarray:
        """Velocity relative to the earth (= air) in NED [m/s]."""
        if self.speed <= 1e-9:
            return np.array([0.0, 0.0, -self.climb_rate])
        g = self.gamma
        return self.speed * np.array(
            [math.cos(g) * math.cos(self.heading), math.cos(g) * math.sin(self.heading), -math.sin(g)])


@dataclass
class VehicleTrim:
    """A converged (or best) vehicle trim.

    Attributes: ``condition``; ``controls`` = (theta0, theta1s, theta1c, theta0_tail) [rad]; ``phi``,
    ``theta``, ``psi`` [rad]; ``state`` the packed airframe state; ``hub_loads`` (6,) shaft axes;
    ``rotor_state`` (a warm start for the rotor); ``power_main``, ``power_tail`` [W] shaft powers;
    ``residual`` max-norm (normalised); ``residuals`` the vector; ``converged``; ``iterations``;
    ``evaluations``;
    ``power_breakdown`` the power budget [W] (:func:`sim.power.power_breakdown`; its ``total`` is the engine
    power).
    """

    condition: FlightCondition
    controls: np.ndarray
    phi: float
    theta: float
    psi: float
    state: np.ndarray
    hub_loads: np.ndarray
    rotor_state: object
    power_main: float
    power_tail: float
    residual: float
    residuals: np.ndarray
    converged: bool
    iterations: int
    evaluations: int
    method: str
    power_breakdown: dict | None = None

    @property
    def power(self) -> float:
        """Main plus tail rotor shaft power [W]."""
        return self.power_main + self.power_tail

    @property
    def power_engine(self) -> float:
        """Engine power [W]: the shaft power through the drive train plus the accessories (what flight tests
        measure); the shaft power when there is no power budget."""
        return self.power if self.power_breakdown is None else float(self.power_breakdown["total"])

    def as_user_dict(self) -> dict:
        """The trim in user units (degrees, kW, knots), as printed by ``helisim trim --json``."""
        c = self.condition
        return {
            "speed_kn": c.speed / KT,
            "climb_fpm": c.speed * math.sin(c.gamma) / FPM if c.speed > 0 else c.climb_rate / FPM,
            "theta0_deg": math.degrees(self.controls[0]),
            "theta1s_deg": math.degrees(self.controls[1]),
            "theta1c_deg": math.degrees(self.controls[2]),
            "theta0_tail_deg": math.degrees(self.controls[3]),
            "pitch_deg": math.degrees(self.theta),
            "roll_deg": math.degrees(self.phi),
            "heading_deg": math.degrees(self.psi),
            "power_kw": self.power_engine / 1e3,
            "power_shaft_kw": self.power / 1e3,
            "power_main_kw": self.power_main / 1e3,
            "power_tail_kw": self.power_tail / 1e3,
            "power_breakdown_kw": None if self.power_breakdown is None else {
                k: (None if v is None else v / 1e3) for k, v in self.power_breakdown.items()},
            "residual": self.residual,
            "converged": bool(self.converged),
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "method": self.method,
        }


def trim_state_vector(cond: FlightCondition, phi: float, theta: float, dpsi: float,
                      lam_tail: float) -> np.ndarray:
    """The packed airframe state of a steady condition with the given attitude (position at the origin,
    altitude handled by the airframe parameters)."""
    psi = cond.heading + dpsi
    q = euler_to_quat(phi, theta, psi)
    from sim.conventions import quat_to_dcm

    R = quat_to_dcm(q)
    v_body = R.T @ cond.velocity_ned()
    w_body = R.T @ np.array([0.0, 0.0, cond.turn_rate])
    return S.new_state(vel_body=v_body, quat=q, rates=w_body, lam_tr=lam_tail)


def periodic_kwargs(rotor, periodic_tol: float) -> dict:
    """Keyword arguments of ``rotor.periodic_mean`` for a trim: a rotor whose periodic state is found by
    time marching (its ``periodic_mean`` takes ``per_tol``) gets the tighter tolerances a trim needs."""
    params = inspect.signature(rotor.periodic_mean).parameters
    return {"tol": periodic_tol, "per_tol": 2e-5} if "per_tol" in params else {}


def trim_residuals(xdot, st, cond: FlightCondition, hover: bool, radius: float, tail_omega) -> np.ndarray:
    """The trim equations: body-axis accelerations (translational / g, angular * R / g, ``radius`` R
    [m]), the sideslip error [rad] unless in ``hover`` and the tail-rotor inflow rate / its ``tail_omega``
    [rad/s] (None: no tail rotor)."""
    ang = radius / G0
    res = [xdot[S.I_U] / G0, xdot[S.I_V] / G0, xdot[S.I_W] / G0,
           xdot[S.I_P] * ang, xdot[S.I_Q] * ang, xdot[S.I_R] * ang]
    if not hover:
        vb = st[S.VEL]
        res.append(math.asin(max(-1.0, min(1.0, vb[1] / max(np.linalg.norm(vb), 1e-9)))) - cond.sideslip)
    if tail_omega is not None:
        res.append(xdot[S.I_LAM_TR] / tail_omega)
    return np.array(res)


def solve_trim(evaluate, x_full, free, steps, lower, upper, tol, max_iter, what: str, last: dict):
    """Newton on the ``free`` unknowns of ``x_full`` (the others held) for ``evaluate(x) -> residuals``;
    a trial point where a rotor finds no periodic state counts as a large residual (its message kept in
    ``last["rotor_error"]``). Evaluates the solution once more, which leaves every rotor in its periodic
    state there. Returns ``(solution, x, residuals, max |residual|)``; raises :class:`TrimFailure` naming
    ``what`` (aircraft and condition) when the solver or the final evaluation fails."""

    def fun(xr):
        xf = x_full.copy()
        xf[free] = xr
        try:
            return evaluate(xf)
        except RuntimeError as e:  # the rotor found no periodic state, or diverged, at this trial point
            last["rotor_error"] = str(e)
            return np.full(len(free), 1e3)

    try:
        sol = newton_solve(fun, x_full[free], steps=steps[free], tol=tol, max_iter=max_iter,
                           lower=lower[free], upper=upper[free])
    except ValueError as e:  # control out of range in the rotor, non-finite derivative
        raise TrimFailure(f"trim {what} failed: {e}") from None
    xf = x_full.copy()
    xf[free] = sol.x
    try:
        r = evaluate(xf)
    except RuntimeError as e:
        raise TrimFailure(f"no trim {what}: main rotor: {e}") from None
    return sol, xf, r, float(np.max(np.abs(r)))


def unconverged(result, xf, names, free, lower, upper, tol, what: str, last: dict) -> TrimFailure:
    """The :class:`TrimFailure` of a trim that did not converge at the unknowns ``xf``, naming those of
    ``free`` at their limits and the last rotor error; carries ``result``."""
    at = [names[i] for i in free if abs(xf[i] - lower[i]) < 1e-9 or abs(xf[i] - upper[i]) < 1e-9]
    extra = f"; at their limits: {', '.join(at)}" if at else ""
    if "rotor_error" in last:
        extra += f"; main rotor: {last['rotor_error']}"
    err = TrimFailure(f"no trim {what}: residual {result.residual:.3g} > {tol:g} after "
                      f"{result.iterations} iterations{extra}")
    err.result = result
    return err


def _initial_guess(cfg, cond: FlightCondition) -> np.ndarray:
    """A physical first guess: momentum-theory collective, shaft-tilt pitch, tail collective for torque."""
    mr = cfg.main_rotor
    R, om = mr.radius, mr.omega
    W = cfg.vehicle.mass * G0
    ct = W / (1.225 * math.pi * R * R * (om * R) ** 2)
    mu = cond.speed / (om * R)
    lam_h = math.sqrt(ct / 2)
    lam = lam_h if mu < 0.05 else max(ct / (2 * math.sqrt(mu * mu + lam_h * lam_h)), 0.2 * lam_h)
    t75 = 6 * ct / (mr.solidity * 5.7) + 1.5 * lam * (1.0 if mu < 0.1 else 0.6)
    theta0 = t75 - 0.75 * mr.twist
    theta1s = -min(0.12, 0.5 * mu)  # forward cyclic grows with speed
    theta = math.radians(3.0) - min(math.radians(8.0), 0.6 * mu)
    return np.array([theta0, theta1s, math.radians(1.0), math.radians(9.0), math.radians(-2.5),
                     theta, 0.0, 0.05])


def trim_vehicle(cfg, rotor, cond: FlightCondition, *, ap=None, x0=None, tol: float = 1e-6,
                 max_iter: int = 25, periodic_tol: float = 1e-8) -> VehicleTrim:
    """Trim the helicopter ``cfg`` with main rotor ``rotor`` (any object of the rotor contract) at
    ``cond``. Raises :class:`TrimFailure` when no trim is found.

    ``x0`` (8,) warm-starts the unknowns (e.g. the trim at the previous speed of a sweep). An aircraft with
    ``[[main_rotors]]`` is trimmed in its inceptors by :func:`sim.trim.aircraft.trim_aircraft` (``rotor``
    then a list with one rotor model per main rotor, or a ``sim.vehicle.Vehicle``).
    """
    from sim.airframe import is_multi_rotor

    if is_multi_rotor(cfg):
        from sim.trim.aircraft import trim_aircraft

        return trim_aircraft(cfg, rotor, cond, ap=ap, x0=x0, tol=tol, max_iter=max_iter,
                             periodic_tol=periodic_tol)
    ap = ap if ap is not None else airframe_params(cfg, altitude0=cond.altitude)
    mr = cfg.main_rotor
    R, omega = mr.radius, mr.omega
    tr_omega = cfg.tail_rotor.omega
    hover = cond.speed < 0.5  # [m/s]: below this the heading relative to the track is free
    free = [0, 1, 2, 3, 4, 5] + ([] if hover else [6]) + [7]
    x_full = np.array(_initial_guess(cfg, cond) if x0 is None else x0, dtype=float)
    if x0 is None:
        # tail-rotor inflow consistent with the guessed collective (quasi-steady, hover value)
        x_full[7] = tail_steady_inflow(x_full[3], 0.0, 0.0, ap.tr)
    cr = mr.control_range
    tr_lo, tr_hi = cfg.tail_rotor.collective_range
    lo_full = np.array([cr.collective[0], cr.longitudinal_cyclic[0], cr.lateral_cyclic[0], tr_lo,
                        -math.radians(60), -math.radians(45), -math.radians(60), -0.3])
    hi_full = np.array([cr.collective[1], cr.longitudinal_cyclic[1], cr.lateral_cyclic[1], tr_hi,
                        math.radians(60), math.radians(45), math.radians(60), 0.3])
    steps_full = np.array([math.radians(0.05)] * 4 + [math.radians(0.05)] * 3 + [1e-4])
    zero_derivs = np.zeros(S.N_STATE)
    last = {}
    pm_kw = periodic_kwargs(rotor, periodic_tol)

    def evaluate(xf):
        th0, th1s, th1c, th0t, phi, theta, dpsi, lam_t = xf
        st = trim_state_vector(cond, phi, theta, dpsi, lam_t)
        # steady: hub motion with zero body-axis derivatives (the turn's centripetal terms are in the kernel)
        hub = hub_motion(ap, st, zero_derivs)
        loads = rotor.periodic_mean(hub, RotorControls(float(th0), float(th1s), float(th1c), omega), **pm_kw)
        xdot, diag = derivs(ap, st, loads, th0t)
        last.update(state=st, loads=loads, diag=diag, hub=hub,
                    controls=RotorControls(float(th0), float(th1s), float(th1c), omega))
        return trim_residuals(xdot, st, cond, hover, R, tr_omega)

    what = f"at {_describe(cond)}"
    sol, xf, r, norm = solve_trim(evaluate, x_full, free, steps_full, lo_full, hi_full, tol, max_iter, what,
                                  last)
    converged = norm < tol
    rotor_state = rotor.get_state() if hasattr(rotor, "get_state") else None
    diag = last["diag"]
    from sim.core.airframe import D_TR_POWER
    from sim.power import power_breakdown

    budget = None
    if converged:
        p_main = float(last["loads"][5] * omega)
        budget = power_breakdown(cfg, rotor, last["hub"], last["controls"], diag, p_main,
                                 hub_drag_loads=_hub_drag(ap, last["state"], diag))

    result = VehicleTrim(
        condition=cond, controls=xf[:4].copy(), phi=float(xf[4]), theta=float(xf[5]),
        psi=float(cond.heading + xf[6]), state=last["state"].copy(),
        hub_loads=np.asarray(last["loads"]).copy(), rotor_state=rotor_state,
        power_main=float(last["loads"][5] * omega), power_tail=float(diag[D_TR_POWER]),
        residual=norm, residuals=r, converged=converged, iterations=sol.iterations,
        evaluations=sol.evaluations, method=sol.method, power_breakdown=budget)
    if not converged:
        names = ("theta0", "theta1s", "theta1c", "theta0_tail", "phi", "theta", "dpsi", "lambda_tail")
        raise unconverged(result, xf, names, free, lo_full, hi_full, tol, what, last)
    return result


def _describe(cond: FlightCondition) -> str:
    s = f"{cond.speed / KT:.1f} kn"
    if cond.climb_rate or cond.flight_path_angle:
        climb = cond.speed * math.sin(cond.gamma) if cond.speed else cond.climb_rate
        s += f", climb {climb / FPM:.0f} ft/min"
    if cond.turn_rate:
        s += f", turn {math.degrees(cond.turn_rate):.1f} deg/s"
    if cond.sideslip:
        s += f", sideslip {math.degrees(cond.sideslip):.1f} deg"
    return s


def _hub_drag(ap, state, diag):
    """The hub-and-mast drag loads (6,) at O, body axes, contained in the airframe's fuselage part."""
    from sim.core.airframe import D_RHO, D_VAIR
    from sim.core.fuselage import hub_drag_add

    out = np.zeros(6)
    hub_drag_add(float(diag[D_VAIR]), float(diag[D_VAIR + 1]), float(diag[D_VAIR + 2]), float(state[S.I_P]),
                 float(state[S.I_Q]), float(state[S.I_R]), float(diag[D_RHO]), ap.fus, out)
    return out

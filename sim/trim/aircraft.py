"""Trim of an aircraft with any number of main rotors (``[[main_rotors]]`` layout): the four inceptors
and the attitude for a steady flight condition.

Unknowns ``x = [stick_lat, stick_lon, collective, pedal, phi, theta, dpsi, lambda_tail]`` (the pilot's
inceptors, which the control mixing turns into every rotor's pitches, ``sim.vehicle``; roll and pitch
attitude; heading of the nose relative to the track; tail-rotor inflow, only with a tail rotor), found
so that the body-axis accelerations vanish (``du..dr = 0``), the sideslip is the condition's and the
tail-rotor inflow is steady; in hover the heading relative to the track is free (fixed, sideslip equation
dropped). Every rotor enters through the rotor contract's ``periodic_mean`` at its own hub motion, so the
full aeroelastic model and the ROM trim the same way (as :func:`sim.trim.trim_vehicle` for the
single-rotor layout, whose residual normalisation and solver this uses: translational accelerations / g,
angular accelerations * R / g with R the first rotor's radius).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sim.config.aircraft import INCEPTORS
from sim.core import state as S
from sim.trim import (
    FlightCondition,
    TrimFailure,
    VehicleTrim,
    _describe,
    periodic_kwargs,
    solve_trim,
    trim_residuals,
    trim_state_vector,
    unconverged,
)
from sim.vehicle import INCEPTOR_LOWER, INCEPTOR_UPPER, Vehicle, momentum_pitch_guess

__all__ = ["MultiRotorTrim", "trim_aircraft", "UNKNOWNS", "multi_trim_unknowns", "trim_sweep_multi",
           "trim_curves_multi_figure"]

UNKNOWNS = (*INCEPTORS, "phi", "theta", "dpsi", "lambda_tail")


@dataclass
class MultiRotorTrim(VehicleTrim):
    """A trim of an aircraft with ``[[main_rotors]]``. Besides :class:`sim.trim.VehicleTrim` (there
    ``controls`` are the pitches in the mixing's order, ``hub_loads`` the sum on the airframe at the CG in
    body axes, ``power_main`` the sum over the main rotors): ``inceptors`` (4,), per rotor ``names``,
    ``pitches`` (n, 3) [rad], ``rotor_loads`` (n, 6) each in its shaft axes at its hub, ``rotor_hubs``
    (their hub motions), ``rotor_states`` (warm starts) and ``rotor_powers`` (n,) [W]."""

    inceptors: np.ndarray = None
    names: tuple = ()
    pitches: np.ndarray = None
    rotor_loads: np.ndarray = None
    rotor_hubs: list = field(default_factory=list)
    rotor_states: list = field(default_factory=list)
    rotor_powers: np.ndarray = None

    def as_user_dict(self) -> dict:
        """The trim in user units: the inceptors, every rotor's pitches and power, attitude, totals."""
        c = self.condition
        from sim.conventions import FPM, KT

        d = {
            "speed_kn": c.speed / KT,
            "climb_fpm": c.speed * math.sin(c.gamma) / FPM if c.speed > 0 else c.climb_rate / FPM,
            **{f"{n}": float(v) for n, v in zip(INCEPTORS, self.inceptors, strict=True)},
            "pitch_deg": math.degrees(self.theta),
            "roll_deg": math.degrees(self.phi),
            "heading_deg": math.degrees(self.psi),
            "power_kw": self.power / 1e3,
            "power_main_kw": self.power_main / 1e3,
            "power_tail_kw": self.power_tail / 1e3,
            "residual": self.residual,
            "converged": bool(self.converged),
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "method": self.method,
        }
        for name, p, pw, f in zip(self.names, self.pitches, self.rotor_powers, self.rotor_loads, strict=True):
            d[f"{name}_theta0_deg"] = math.degrees(p[0])
            d[f"{name}_theta1s_deg"] = math.degrees(p[1])
            d[f"{name}_theta1c_deg"] = math.degrees(p[2])
            d[f"{name}_thrust_N"] = float(-f[2])
            d[f"{name}_power_kw"] = float(pw) / 1e3
        return d


def _initial_guess(veh: Vehicle, cond: FlightCondition) -> np.ndarray:
    cfg = veh.cfg
    th0 = momentum_pitch_guess(cfg, cond.speed, 1.0 / veh.n_rotors)
    mu = cond.speed / (cfg.main_rotor.omega * cfg.main_rotor.radius)
    pitches = [(th0, -min(0.12, 0.5 * mu), 0.0) for _ in veh.places]
    inc = veh.inceptors_for(pitches, math.radians(9.0))
    theta = -min(math.radians(8.0), 0.6 * mu)
    return np.r_[inc, 0.0, theta, 0.0, 0.05]


def trim_aircraft(cfg, rotors, cond: FlightCondition, *, ap=None, x0=None, tol: float = 1e-6,
                  max_iter: int = 25, periodic_tol: float = 1e-8) -> MultiRotorTrim:
    """Trim the aircraft ``cfg`` with its main-rotor models ``rotors`` (a list, one per ``cfg.rotors``
    entry, or a :class:`sim.vehicle.Vehicle`) at ``cond``. ``x0`` (8,) warm-starts the unknowns
    (:data:`UNKNOWNS`). Raises :class:`sim.trim.TrimFailure` when no trim is found."""
    from sim.airframe import airframe_params
    from sim.core.airframe import D_TR_POWER
    from sim.core.tail_rotor import steady_inflow as tail_steady_inflow

    veh = rotors if isinstance(rotors, Vehicle) else Vehicle(cfg, rotors, ap or airframe_params(
        cfg, altitude0=cond.altitude))
    has_tail = veh.tail_row is not None
    hover = cond.speed < 0.5  # [m/s]: below this the heading relative to the track is free
    free = [0, 1, 2, 3, 4, 5] + ([] if hover else [6]) + ([7] if has_tail else [])
    x_full = np.array(_initial_guess(veh, cond) if x0 is None else x0, dtype=float)
    if x0 is None and has_tail:
        x_full[7] = tail_steady_inflow(veh.pitches(x_full[:4])[1], 0.0, 0.0, veh.ap.tr)
    lo_full = np.r_[INCEPTOR_LOWER, -math.radians(60), -math.radians(45), -math.radians(60), -0.3]
    hi_full = np.r_[INCEPTOR_UPPER, math.radians(60), math.radians(45), math.radians(60), 0.3]
    gains = np.max(np.abs(veh.matrix), axis=0)
    steps_full = np.r_[math.radians(0.05) / np.where(gains > 0, gains, 1.0), [math.radians(0.05)] * 3, 1e-4]
    tr_omega = cfg.tail_rotor.omega if has_tail else None
    last = {}
    pm_kw = [periodic_kwargs(rot, periodic_tol) for rot in veh.rotors]

    def evaluate(xf):
        inc, (phi, theta, dpsi, lam_t) = xf[:4], xf[4:8]
        st = trim_state_vector(cond, phi, theta, dpsi, lam_t if has_tail else 0.0)
        hubs = veh.hub_motions(st, np.zeros(S.N_STATE))
        ctl, _ = veh.rotor_controls(inc)
        loads = [rot.periodic_mean(h, c, **kw) for rot, h, c, kw in zip(veh.rotors, hubs, ctl, pm_kw,
                                                                         strict=True)]
        xdot, diag = veh.derivs(st, loads, inc)
        last.update(state=st, loads=loads, hubs=hubs, diag=diag)
        return trim_residuals(xdot, st, cond, hover, cfg.main_rotor.radius, tr_omega)

    what = f"of {cfg.name} at {_describe(cond)}"
    sol, xf, r, norm = solve_trim(evaluate, x_full, free, steps_full, lo_full, hi_full, tol, max_iter, what,
                                  last)
    loads = np.array(last["loads"])
    pitches, _ = veh.pitches(xf[:4])
    powers = veh.powers(loads)
    controls = veh.offset + veh.matrix @ xf[:4]
    result = MultiRotorTrim(
        condition=cond, controls=controls, phi=float(xf[4]), theta=float(xf[5]),
        psi=float(cond.heading + xf[6]), state=last["state"].copy(), hub_loads=veh.body_loads(loads),
        rotor_state=None, power_main=float(np.sum(powers)), power_tail=float(last["diag"][D_TR_POWER]),
        residual=norm, residuals=r, converged=norm < tol, iterations=sol.iterations,
        evaluations=sol.evaluations, method=sol.method, inceptors=xf[:4].copy(),
        names=tuple(p.name for p in veh.places), pitches=np.array(pitches), rotor_loads=loads,
        rotor_hubs=list(last["hubs"]),
        rotor_states=[rot.get_state() if hasattr(rot, "get_state") else None for rot in veh.rotors],
        rotor_powers=powers)
    if not result.converged:
        raise unconverged(result, xf, UNKNOWNS, free, lo_full, hi_full, tol, what, last)
    return result


def multi_trim_unknowns(trim: MultiRotorTrim) -> np.ndarray:
    """The unknowns of :func:`trim_aircraft` (its ``x0``, :data:`UNKNOWNS`) of a solved trim."""
    return np.array([*trim.inceptors, trim.phi, trim.theta, trim.psi - trim.condition.heading,
                     trim.state[S.I_LAM_TR]], dtype=float)


def trim_sweep_multi(cfg, rotors, speeds_kn, *, climb_fpm: float = 0.0, altitude_m: float = 0.0,
                     on_point=None):
    """Trims of an aircraft with several main rotors at every speed [kn], each warm-started from the
    previous solution (its unknowns and every rotor's periodic state); a speed that does not trim gives
    ``converged: false`` with the error and the sweep goes on. Returns ``(MultiRotorTrim or None, user
    dict)`` per speed; ``on_point(d)`` after each."""
    veh = rotors if isinstance(rotors, Vehicle) else Vehicle(cfg, rotors)
    out, x0, states = [], None, None
    for v in speeds_kn:
        cond = FlightCondition.from_user(speed_kn=v, climb_fpm=climb_fpm, altitude_m=altitude_m)
        if states is not None:
            for rot, st in zip(veh.rotors, states, strict=True):
                if st is not None:
                    rot.set_state(st)
        try:
            tr = trim_aircraft(cfg, veh, cond, x0=x0)
            d = tr.as_user_dict()
            x0, states = multi_trim_unknowns(tr), tr.rotor_states
        except TrimFailure as e:
            tr = getattr(e, "result", None)
            d = tr.as_user_dict() if tr is not None else {"speed_kn": v, "converged": False}
            d.update(error=str(e), converged=False)
            tr = None
        out.append((tr, d))
        if on_point is not None:
            on_point(d)
    return out


def trim_curves_multi_figure(points: list[dict], names, title: str = "trim curves"):
    """Matplotlib figure of the trim curves of an aircraft with several main rotors against airspeed
    (the layout of Mazzeo et al. 2024, Fig. 6): the pilot's controls (inceptors, normalised travel) and the
    attitude, then every rotor's blade pitches and the power. ``points``: the user dicts of
    :func:`trim_sweep_multi` (or several sweeps, each dict with a ``rotor`` key: drawn per rotor model)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(2, 2, figsize=(11, 7.5), sharex=True)
    models = sorted({d.get("rotor", "") for d in points})
    styles = {m: s for m, s in zip(models, ("-", "--", ":", "-."), strict=False)}
    marks = {m: k for m, k in zip(models, ("o", "s", "^", "v"), strict=False)}
    for m in models:
        ok = [d for d in points if d.get("converged") and d.get("rotor", "") == m]
        if not ok:
            continue
        v = [d["speed_kn"] * 0.514444 for d in ok]
        tag = f" ({m})" if m else ""
        ls, mk = styles[m], marks[m]
        for k, c in zip(INCEPTORS, ("C0", "C1", "C2", "C3"), strict=True):
            axs[0, 0].plot(v, [d[k] for d in ok], ls, marker=mk, color=c, label=k + tag)
        for k, c in (("pitch_deg", "C4"), ("roll_deg", "C5")):
            axs[0, 1].plot(v, [d[k] for d in ok], ls, marker=mk, color=c, label=k.split("_")[0] + tag)
        for j, name in enumerate(names):
            for k, c in (("theta0", f"C{2 * j}"), ("theta1s", f"C{2 * j + 1}"), ("theta1c", f"C{2 * j + 6}")):
                key = f"{name}_{k}_deg"
                if key in ok[0]:
                    axs[1, 0].plot(v, [d[key] for d in ok], ls, marker=mk, color=c, ms=4,
                                   label=f"{name} {k}{tag}")
        axs[1, 1].plot(v, [d["power_kw"] for d in ok], ls, marker=mk, color="k", label="total" + tag)
    axs[0, 0].set_ylabel("inceptors [-]")
    axs[0, 1].set_ylabel("attitude [deg]")
    axs[1, 0].set_ylabel("blade pitch [deg]")
    axs[1, 1].set_ylabel("power [kW]")
    for ax in axs.flat:
        ax.grid(True, alpha=0.4)
        ax.legend(fontsize=7)
    for ax in axs[1]:
        ax.set_xlabel("airspeed [m/s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig

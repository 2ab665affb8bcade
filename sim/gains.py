"""Pilot-model gains designed from the linear models: LQR with integral action, scheduled over speed.

Regenerate the committed table ``sim/config/bo105_pilot_gains.npz`` with::

    python -m sim.gains [--speeds-kn 0,20,40,80,120] [--out FILE.npz] [--plot-poles FILE.png]

Design (per speed, on the quasi-static reduced model of :mod:`sim.linearize`):

1. the 8-state model [u w q theta v p phi r] is extended by the heading and the altitude kinematics
   (psi' = (q sin phi + r cos phi) / cos theta, h' = -v_down), differenced at trim: 10 states x;
2. the inputs are converted from blade pitches to inceptor travel with the linear mapping of
   :mod:`sim.core.actuators` (``d theta0 / d collective = hi - lo``, ``d theta1s / d stick_lon =
   -(hi - lo) / 2``, ``d theta1c / d stick_lat = -(hi - lo) / 2``,
   ``d theta0_tail / d pedal = -(hi - lo) / 2``),
   so the gains are in inceptor travel per SI unit of error, the unit of :class:`sim.pilot.PilotGains`;
3. the pilot model's outputs y = C x over :data:`sim.pilot.ERROR_CHANNELS` (vx, vy, climb, alt, phi, theta,
   psi, p, q, r) are differenced from :func:`sim.pilot.measure`; C is square and invertible;
4. LQR (python-control ``lqr``, scipy backend) on x augmented with the integrals of the held outputs
   (vx, vy, alt, psi), weights by Bryson's rule (:data:`MAX_DEVIATION`, :data:`MAX_INCEPTOR`):
   ``u = -Kx x - Kz z``. The pilot law ``delta = K e + Ki I`` with ``e = r - y = -C x`` and ``I = -z``
   gives ``K = Kx C^-1`` and ``Ki = Kz`` on the integrated channels;
5. the integrators the pilot model uses in other phases are mapped from the same design: the climb-rate
   integral is the altitude error (``Ki[:, climb] = Ki[:, alt]``), the yaw-rate integral the heading error
   (``Ki[:, r] = Ki[:, psi]``); the roll and pitch attitude integrals (phases without a speed loop) come
   from a second LQR with integrals of (phi, theta, alt, psi) instead of (vx, vy, alt, psi).

:func:`closed_loop_poles` closes the pilot law with the phase masks of :class:`sim.pilot.Phase` on the
linear model, so every phase of every shipped scenario can be checked for stability before flying.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from sim.conventions import euler_to_quat, quat_to_dcm
from sim.pilot import (
    ERROR_CHANNELS,
    PilotGains,
    default_gains,
    designed_gains_path,
    measure,
    pilot_state,
)

__all__ = ["MAX_DEVIATION", "MAX_INCEPTOR", "design_model", "inceptor_matrix", "lqr_gains", "design_gains",
           "closed_loop_poles", "phase_stability", "main"]

DESIGN_STATES = ("u", "w", "q", "theta", "v", "p", "phi", "r", "psi", "h")
_E = {n: i for i, (n, _, _) in enumerate(ERROR_CHANNELS)}
N_ERR = len(ERROR_CHANNELS)

MAX_DEVIATION = {"u": 1.5, "w": 1.0, "q": 1.0, "theta": 0.1, "v": 1.5, "p": 1.0, "phi": 0.1, "r": 0.5,
                 "psi": 0.1, "h": 1.5, "int_vx": 4.0, "int_vy": 4.0, "int_alt": 6.0, "int_psi": 0.4,
                 "int_phi": 0.3, "int_theta": 0.3}
"""Bryson's-rule maximum deviations of the design states (SI, rad) and integrals (unit x s)."""
MAX_INCEPTOR = np.array([0.06, 0.05, 0.06, 0.1])
"""Bryson's-rule maximum feedback travel of (stick_lat, stick_lon, collective, pedal)."""


def inceptor_matrix(cfg) -> np.ndarray:
    """(4, 4) d(pitch)/d(inceptor): rows (theta0, theta1s, theta1c, theta0_tail), columns
    (stick_lat, stick_lon, collective, pedal) [rad per unit travel] (:mod:`sim.core.actuators`) of a
    single-rotor aircraft (the linear models of ``sim.linearize_multi`` take the inceptors already)."""
    from sim.controls import control_params

    cp = control_params(cfg)
    span = cp.hi - cp.lo
    T = np.zeros((4, 4))
    T[0, 2] = span[0]
    T[1, 1] = -0.5 * span[1]
    T[2, 0] = -0.5 * span[2]
    T[3, 3] = -0.5 * span[3]
    return T


def _packed10(trim, x10):
    from sim.core import state as S

    st = np.array(trim.state, dtype=float)
    u, w, q, th, v, p, ph, r, psi, h = x10
    st[S.I_U], st[S.I_V], st[S.I_W] = u, v, w
    st[S.I_P], st[S.I_Q], st[S.I_R] = p, q, r
    st[S.QUAT] = euler_to_quat(ph, th, psi)
    st[S.I_ZD] = -h
    return st


def _x10_of(trim):
    from sim.core import state as S

    st = trim.state
    return np.array([st[S.I_U], st[S.I_W], st[S.I_Q], trim.theta, st[S.I_V], st[S.I_P], trim.phi, st[S.I_R],
                     trim.psi, -st[S.I_ZD]])


def _kin(x10):
    u, w, q, th, v, p, ph, r, psi, h = x10
    psidot = (q * math.sin(ph) + r * math.cos(ph)) / math.cos(th)
    vd = (quat_to_dcm(euler_to_quat(ph, th, psi)) @ np.array([u, v, w]))[2]
    return np.array([psidot, -vd])


def _pilot_y(trim, x10):
    return measure(pilot_state(_packed10(trim, x10)), 0.0).y


def _jac(fun, x0, h=1e-6):
    cols = []
    for i in range(len(x0)):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        cols.append((fun(xp) - fun(xm)) / (2 * h))
    return np.array(cols).T


def design_model(lm, cfg):
    """(A, B, C) of the 10-state design model of the linear model ``lm`` (module docstring): A (10x10), B
    (10x4) in inceptor travel, C (10x10) from the design states to the pilot outputs."""
    A8, B8 = np.asarray(lm.reduced.A), np.asarray(lm.reduced.B)
    trim = lm.trim
    x0 = _x10_of(trim)
    K = _jac(_kin, x0)
    A = np.zeros((10, 10))
    A[:8, :8] = A8
    A[8:, :] = K
    B = np.zeros((10, 4))
    from sim.config.aircraft import INCEPTORS

    inceptors = tuple(getattr(lm.reduced, "input_labels", ())) == INCEPTORS  # sim.linearize_multi: in travel
    B[:8] = B8 if inceptors else B8 @ inceptor_matrix(cfg)
    C = _jac(lambda x: _pilot_y(trim, x), x0)
    # heading errors are wrapped: differentiate psi away from the +-pi seam (C[psi, psi] = 1 exactly)
    C[_E["psi"]] = 0.0
    C[_E["psi"], 8] = 1.0
    return A, B, C


def lqr_gains(A, B, C, integrate=("vx", "vy", "alt", "psi")):
    """LQR with integral action on the outputs ``integrate`` (module docstring). Returns (K, Ki) in the
    pilot's form: (4, 10) each over :data:`ERROR_CHANNELS` (Ki nonzero only on ``integrate``)."""
    import control as ct

    n, m = A.shape[0], B.shape[1]
    rows = [_E[c] for c in integrate]
    ni = len(rows)
    Ci = C[rows]
    Aa = np.zeros((n + ni, n + ni))
    Aa[:n, :n] = A
    Aa[n:, :n] = Ci
    Ba = np.vstack([B, np.zeros((ni, m))])
    qd = [MAX_DEVIATION[s] for s in DESIGN_STATES] + [MAX_DEVIATION[f"int_{c}"] for c in integrate]
    Q = np.diag(1.0 / np.square(qd))
    R = np.diag(1.0 / np.square(MAX_INCEPTOR))
    Ka, _, _ = ct.lqr(Aa, Ba, Q, R, method="scipy")
    Kx, Kz = Ka[:, :n], Ka[:, n:]
    K = Kx @ np.linalg.inv(C)
    Ki = np.zeros((m, N_ERR))
    Ki[:, rows] = Kz
    return K, Ki


def design_gains(models, cfg, note: str = "") -> PilotGains:
    """A :class:`PilotGains` table from linear models (one per speed, ascending)."""
    models = sorted(models, key=lambda lm: lm.trim.condition.speed)
    speeds = np.array([lm.trim.condition.speed for lm in models])
    Ks, Kis = [], []
    for lm in models:
        A, B, C = design_model(lm, cfg)
        K, Ki = lqr_gains(A, B, C, ("vx", "vy", "alt", "psi"))
        _, Ki_att = lqr_gains(A, B, C, ("phi", "theta", "alt", "psi"))
        Ki[:, _E["phi"]] = Ki_att[:, _E["phi"]]
        Ki[:, _E["theta"]] = Ki_att[:, _E["theta"]]
        Ki[:, _E["climb"]] = Ki[:, _E["alt"]]
        Ki[:, _E["r"]] = Ki[:, _E["psi"]]
        Ks.append(K)
        Kis.append(Ki)
    base = default_gains()
    return PilotGains(speeds, np.array(Ks), np.array(Kis), base.i_limit, base.rate_limit,
                      note=note or "LQR with integral action on the quasi-static linear models (sim.gains)")


def closed_loop_poles(A, B, C, K, Ki, mask, imask, rows=None) -> np.ndarray:
    """Eigenvalues of the design model closed by the pilot law with error mask ``mask`` and integrator mask
    ``imask`` (10,) and closed-loop inceptor rows ``rows`` (4,) (:meth:`sim.pilot.Phase.masks`)."""
    rows = np.ones(4) if rows is None else np.asarray(rows, float)
    ii = [i for i in range(N_ERR) if imask[i]]
    n = A.shape[0]
    Km = (rows[:, None] * K) * np.asarray(mask)[None, :]
    Kim = (rows[:, None] * Ki)[:, ii]
    # x' = A x + B (-Km C x + Kim I);  I' = -C[ii] x
    Acl = np.zeros((n + len(ii), n + len(ii)))
    Acl[:n, :n] = A - B @ Km @ C
    Acl[:n, n:] = B @ Kim
    Acl[n:, :n] = -C[ii]
    return np.linalg.eigvals(Acl)


def phase_stability(A, B, C, K, Ki, phase) -> float:
    """Largest real part [1/s] of the closed-loop poles of a :class:`sim.pilot.Phase`, ignoring the exact
    zeros of quantities nobody holds (heading, altitude without their loop)."""
    from sim.pilot import INCEPTOR_CHANNELS as IC

    m, im = phase.masks()
    rows = np.array([0.0 if c in phase.open_loop else 1.0 for c in IC])
    lam = closed_loop_poles(A, B, C, K, Ki, m, im, rows)
    lam = lam[np.abs(lam) > 1e-7]
    return float(lam.real.max())


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sim.gains", description=__doc__.split("\n\n")[0])
    p.add_argument("--speeds-kn", default="0,20,40,80,120",
                   help="design speeds [kn] (comma list or A:B:STEP)")
    p.add_argument("--out", default=None, help="gain table to write (.npz; default: the aircraft's, "
                   "sim/config/<aircraft>_pilot_gains.npz)")
    p.add_argument("--aircraft", "--config", dest="config", default=None,
                   help="aircraft: a shipped name (bo105, side_by_side) or a TOML file (default: the Bo-105)")
    p.add_argument("--plot-poles", default=None, metavar="FILE.png", help="pole map over the design speeds")
    p.add_argument("--models-json", default=None, metavar="FILE.json", help="also write the linear models")
    args = p.parse_args(argv)
    import json

    from sim.airframe import is_multi_rotor
    from sim.config.aircraft import load_aircraft
    from sim.linearize import linearize_at
    from sim.loop import make_rotor
    from sim.scenario import load_scenario, shipped_scenarios
    from sim.sweep import parse_speeds, trim_unknowns
    from sim.trim import FlightCondition, trim_vehicle

    speeds = parse_speeds(args.speeds_kn)
    cfg = load_aircraft(args.config)
    out = args.out or str(designed_gains_path(None if args.config is None else cfg))
    multi = is_multi_rotor(cfg)
    if multi:
        from sim.linearize_multi import linearize_multi
        from sim.trim.aircraft import multi_trim_unknowns, trim_aircraft
        from sim.vehicle import Vehicle, make_rotors

        veh = Vehicle(cfg, make_rotors(cfg, "full"))
    else:
        rotor = make_rotor("full", cfg)
    models = []
    x0 = None
    for v in speeds:
        if multi:
            tr = trim_aircraft(cfg, veh, FlightCondition.from_user(speed_kn=v), x0=x0)
            x0 = multi_trim_unknowns(tr)
            lm = linearize_multi(cfg, veh, tr, check=False)
        else:
            tr = trim_vehicle(cfg, rotor, FlightCondition.from_user(speed_kn=v), x0=x0)
            x0 = trim_unknowns(tr)
            lm = linearize_at(cfg, rotor, tr, check=False)
        models.append(lm)
        print(f"{v:g} kn: " + ", ".join(f"{m.name} {m.eigenvalue.real:.3f}{m.eigenvalue.imag:+.3f}j"
                                       for m in lm.modes), flush=True)
    gains = design_gains(models, cfg, note=f"LQR with integral action on the quasi-static linear models at "
                                          f"{', '.join(f'{v:g}' for v in speeds)} kn (python -m sim.gains)")
    scen = [load_scenario(path) for path in shipped_scenarios()]
    phases = [ph for sc in scen if Path(sc.aircraft).resolve() == Path(cfg.path).resolve()
              for ph in sc.pilot.phases]
    worst, worst_open = -math.inf, -math.inf
    for lm in models:
        A, B, C = design_model(lm, cfg)
        K, Ki = gains.at(lm.trim.condition.speed)
        for ph in phases:
            s = phase_stability(A, B, C, K, Ki, ph)
            if ph.open_loop:  # an inceptor deliberately left open: the bare vehicle's modes on that axis
                worst_open = max(worst_open, s)
            else:
                worst = max(worst, s)
    print(f"largest closed-loop real part over the design speeds and every closed-loop shipped phase: "
          f"{worst:.4f} 1/s (phases with open-loop inceptors: {worst_open:.4f} 1/s)")
    gains.save(out)
    print(f"wrote {out}")
    if args.plot_poles:
        from sim.plots import pole_map_figure, save_png

        save_png(pole_map_figure([lm.as_dict() for lm in models]), args.plot_poles)
    if args.models_json:
        from rotor_db.atomic import atomic_write_text

        atomic_write_text(args.models_json, json.dumps([lm.as_dict() for lm in models]))
    return 0 if worst < 0 else 1


if __name__ == "__main__":
    sys.exit(main())

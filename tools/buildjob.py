"""One job of the database build: one flight condition (mu, mu_z) with the full aeroelastic rotor.

``run_job(spec) -> dict`` (plain dicts in and out, so any ``concurrent.futures`` executor or Dask can
ship them):

1. the hub motion of steady flight at the condition: hub velocity relative to the air in shaft (=
   hub-wind) axes ``(mu, 0, -mu_z) Omega R``, no rotation, 1 g specific force along the shaft
   (:func:`hub_at`);
2. the rotor trimmed from rest (cold start: a job's result never depends on which job ran before it on
   the same worker) with ``sim.rotor.aeroelastic.trim.trim_rotor`` to the thrust target and hub roll and
   pitch moments, with the collective range widened by ``collective_margin_deg`` and both cyclic ranges
   (theta1s, theta1c) by ``cyclic_margin_deg`` on both sides (the database needs a reference point at
   every condition of its box, also where the aircraft itself would run out of collective, e.g. a fast
   climb in hover, or where the excitation around a trim close to a cyclic limit crosses it, e.g. the
   fast-climb corner at 140 kn; the flown controls are limited by the loop). The widened ranges hold for
   the database trim and excitation of the job only. The thrust target is ``load_factor * m g`` (m from the
   aircraft config) or an explicit ``thrust_N``, and the moments are ``roll_moment_N_m``,
   ``pitch_moment_N_m`` (default 0) -- see the ``[trim]`` table of the build config; with ``targets =
   "vehicle"`` all three come from the level-flight vehicle trim at the condition's mu
   (``tools/trimtargets.py``, written into the spec by :func:`job_spec`);
3. for each amplitude ratio, from the trimmed periodic state: a multisine on all 9 inputs
   (``tools/excitation.py``) marched for ``settle_revs`` + ``revs_per_period`` revolutions; the last
   ``revs_per_period`` revolutions, minus the periodic trim response f0(psi) of the trimmed revolution,
   give the 0th-harmonic FRFs.

Hub kinematics of the excitation (shaft axes, perturbations d of velocity dv and rates dw about the
steady condition with v0, zero rotation): velocity ``v0 + dv``, angular velocity ``dw``, specific force
``acc0 + d(dv)/dt + dw x (v0 + dv)`` (the rigid-body kinematics of a frame moving with velocity v and
rotating at w through still air); gravity is kept at its trim direction (attitude is not a ROM input).
The hub angular acceleration is NOT applied (zero), exactly as the flight loop couples the rotor
(``sim/loop.py``: the blades' rotational inertia stays in the rigid body, the rotor sees the hub motion
without angular acceleration): the database must describe the rotor as the loop drives it.

Deterministic content that does not scale with the excitation (the slowly decaying residual of the
lightly damped lag modes left by the periodic trim, even-order nonlinearity) is cancelled by pairs of
runs of opposite sign: when the amplitude ratios hold ``+a`` and ``-a`` (the first ratio and its
negative), ``H = (y(+a) - y(-a)) / (2 a)`` and every other ratio b gives ``H_b = (y(b) - n) / b`` with
``n = (y(+a) + y(-a)) / 2``, for the two-amplitude linearity check. With two such pairs (``+-a1``,
``+-a2``) the FRF is their extrapolation to zero amplitude, ``(a1^2 H_a2 - a2^2 H_a1) / (a1^2 - a2^2)``:
it removes the cubic intermodulation of the 9 inputs excited together, which the odd part keeps
(``tools.excitation`` module docstring; the shipped config, ``[excitation]``).
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from tools.excitation import (
    amplitude_estimates,
    design_multisine,
    frf_from_run,
    input_signals,
    linearity_metrics,
    significant_pairs,
    zero_amplitude_limit,
)

__all__ = ["run_job", "hub_at", "job_spec", "warm_up"]

_ROTORS: dict = {}


def _rotor(aircraft, model_opts: dict, collective_margin: float = 0.0, cyclic_margin: float = 0.0):
    """The aeroelastic rotor of this process for (aircraft, options), built once (the modes are not free);
    ``collective_margin`` [rad] widens its collective range and ``cyclic_margin`` [rad] both its cyclic
    ranges (theta1s, theta1c) on both sides, from the aircraft config's ranges (database trim and
    excitation only: every call sets the ranges afresh, so a margin never carries over to the next
    job)."""
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor

    key = (aircraft, tuple(sorted(model_opts.items())))
    if key not in _ROTORS:
        _ROTORS[key] = AeroelasticRotor(aircraft, **model_opts)
    rotor = _ROTORS[key]
    if not hasattr(rotor, "_range0"):
        rotor._range0 = rotor.model.control_range
    (lo, hi), (s_lo, s_hi), (c_lo, c_hi) = rotor._range0
    rotor.model = rotor.model._replace(
        control_range=((lo - collective_margin, hi + collective_margin),
                       (s_lo - cyclic_margin, s_hi + cyclic_margin),
                       (c_lo - cyclic_margin, c_hi + cyclic_margin)))
    return rotor


def hub_at(mu: float, mu_z: float, omega_r: float, rho: float, a: float):
    """Steady hub motion with hub-wind flight parameters (mu, mu_z): velocity ``(mu, 0, -mu_z) Omega R``
    in shaft axes and a specific force of 1 g along the shaft, ``(0, 0, -g)``, at every condition.

    A (mu, mu_z) point stands for every combination of airspeed, shaft tilt and climb rate with that
    velocity at the disc; taking the specific force along the shaft (the direction of the thrust that
    carries the weight at load factor 1) keeps the blade-weight loads the same at every condition and
    smooth through hover. (Reading (mu, mu_z) as level flight instead would put the shaft at +-90 deg
    at axial flow and flip 1 g of blade weight in-plane across mu_z = 0.)"""
    from sim.conventions import G0
    from sim.rotor.contract import HubMotion

    vel = np.array([mu * omega_r, 0.0, -mu_z * omega_r])
    return HubMotion(vel=vel, omega_b=np.zeros(3), acc=np.array([0.0, 0.0, -G0]), alpha=np.zeros(3),
                     rho=float(rho), a=float(a))


def warm_up(spec: dict) -> float:
    """Compile (first time) or load from the numba cache every kernel a job uses, with a tiny run of
    the same rotor model: two revolutions at constant inputs (trim path) and one with input rows
    (excitation path). Returns the wall time [s]. Run once in the driver before fanning out, so that
    workers only read the cache (concurrent first-time cache writes crash numba: numba issues #4807,
    #10128)."""
    from sim.rotor.aeroelastic.trim import periodic_state
    from sim.rotor.contract import RotorControls

    t0 = time.perf_counter()
    rotor = _rotor(spec["aircraft"], spec["model"])
    m = rotor.model
    hub = hub_at(0.05, 0.0, m.omega * m.radius, 1.225, 340.294)
    c = RotorControls(0.5 * (m.control_range[0][0] + m.control_range[0][1]), 0.0, 0.0, m.omega)
    rotor.reset()
    try:
        periodic_state(rotor, hub, c, max_revs=2, min_revs=1)
    except Exception:  # noqa: BLE001 - not converging in 2 revolutions is expected; the kernels are loaded
        pass
    n = rotor.steps_per_rev
    from sim.rotor.aeroelastic.rotor import input_row

    rows = np.repeat(input_row(hub, c)[None, :], n + 1, axis=0)
    rotor.run_rows(rows, n, rotor.dpsi / m.omega)
    rotor.reset()
    return time.perf_counter() - t0


def trim_guess(rotor, mu: float, mu_z: float, thrust: float, rho: float):
    """Starting controls of the rotor trim at (mu, mu_z): momentum inflow
    ``lambda_i = C_T / (2 sqrt(mu^2 + (mu_z + lambda_i)^2))`` (fixed point), collective from blade-element
    theory ``theta_75 = (6 C_T / (sigma a) + 1.5 (mu_z + lambda_i)) / (1 + 1.5 mu^2)`` (a = 5.7 / rad),
    forward longitudinal cyclic ``theta1s = -0.3 mu`` and ``theta1c = 0.05 mu`` [rad] (the Newton trim
    from theta1s = 0 runs into the cyclic limits above about 100 kn). Clipped to the control ranges."""
    from sim.rotor.contract import RotorControls

    m = rotor.model
    R, om = m.radius, m.omega
    ct = thrust / (rho * math.pi * R * R * (om * R) ** 2)
    lam = math.sqrt(max(ct, 1e-6) / 2.0)
    for _ in range(50):
        lam = 0.5 * lam + 0.5 * ct / (2.0 * math.sqrt(mu * mu + (mu_z + lam) ** 2))
    t75 = (6.0 * ct / (m.solidity * 5.7) + 1.5 * (mu_z + lam)) / (1.0 + 1.5 * mu * mu)
    x = (t75 - 0.75 * m.params.twist, -0.3 * mu, 0.05 * mu)
    lo_hi = m.control_range
    x = [min(max(v, lo + 1e-6), hi - 1e-6) for v, (lo, hi) in zip(x, lo_hi, strict=True)]
    return RotorControls(float(x[0]), float(x[1]), float(x[2]), om)


def job_spec(cfg, index: int, mu: float, mu_z: float, schedule: dict | None = None) -> dict:
    """The plain-dict job of condition ``index`` (everything the job needs; also its cache identity).
    With ``[trim] targets = "vehicle"`` the ``schedule`` of ``tools.trimtargets`` (required) gives the
    thrust and hub moments at ``mu``, written into the spec's trim as ``thrust_N``, ``roll_moment_N_m``
    and ``pitch_moment_N_m``."""
    trim = dict(cfg.trim)
    if trim.get("targets", "fixed") == "vehicle":
        from tools.trimtargets import targets_at

        if schedule is None:
            raise ValueError(f"{cfg.path}: [trim] targets = 'vehicle' needs the vehicle-trim schedule")
        trim["thrust_N"], trim["roll_moment_N_m"], trim["pitch_moment_N_m"] = targets_at(schedule, float(mu))
    return {"index": int(index), "mu": float(mu), "mu_z": float(mu_z), "aircraft": cfg.aircraft,
            "model": dict(cfg.model), "trim": trim, "excitation": dict(cfg.excitation),
            "amplitudes": list(cfg.amplitudes)}


def _rows(rotor, hub, controls, des, n_steps, dt, scale):
    """Input rows (n_steps + 1, 18) of the multisine at the step boundaries and the perturbations."""
    from sim.rotor.aeroelastic import dynamics as dyn
    from sim.rotor.aeroelastic.rotor import input_row

    t = np.arange(n_steps + 1) * dt
    x, xd = input_signals(des, t, scale)
    rows = np.repeat(input_row(hub, controls)[None, :], n_steps + 1, axis=0)
    dv, dw = x[:, 0:3], x[:, 3:6]
    vel = hub.vel[None, :] + dv
    rows[:, dyn.IN_VEL:dyn.IN_VEL + 3] = vel
    rows[:, dyn.IN_OMEGA_HUB:dyn.IN_OMEGA_HUB + 3] = dw
    rows[:, dyn.IN_ACC:dyn.IN_ACC + 3] = hub.acc[None, :] + xd[:, 0:3] + np.cross(dw, vel)
    rows[:, dyn.IN_ALPHA_HUB:dyn.IN_ALPHA_HUB + 3] = 0.0  # as the loop couples the rotor (module doc)
    rows[:, dyn.IN_THETA0] += x[:, 6]
    rows[:, dyn.IN_THETA1S] += x[:, 7]
    rows[:, dyn.IN_THETA1C] += x[:, 8]
    return rows


def run_job(spec: dict) -> dict:
    """Trim, excite and extract the FRFs at one condition (see the module docstring).

    Returns a dict: ``status`` ("ok" or "failed"), ``message``; when ok: ``H`` (6, 9, n_l) complex at
    the first amplitude ratio, or its zero-amplitude limit from two +-pairs (``extrapolation`` says
    which), ``H_all`` (n_amplitudes, 6, 9, n_l) one estimate per amplitude
    (``tools.excitation.amplitude_estimates``), ``omega`` (9, n_l) [rad/s], ``x0`` (9,)
    trim inputs (hub-wind u, v, w, p, q, r, theta0, theta1s, theta1c), ``f0`` (6,) trim mean hub loads,
    ``coherence`` (n_ratios, 6), ``linearity_max``, ``linearity_frac_above_5pct``, ``flapping`` (3,)
    [rad], ``trim_iterations``, ``wall_s``, ``steps``, ``pid``.
    """
    from sim.rotor.aeroelastic.rotor import RotorDivergence
    from sim.rotor.aeroelastic.trim import TrimError, trim_rotor
    t_start = time.perf_counter()
    rotor = _rotor(spec["aircraft"], spec["model"],
                   math.radians(spec["trim"].get("collective_margin_deg", 0.0)),
                   math.radians(spec["trim"].get("cyclic_margin_deg", 0.0)))
    m = rotor.model
    omega, R = m.omega, m.radius
    tr_cfg, ex = spec["trim"], spec["excitation"]
    hub = hub_at(spec["mu"], spec["mu_z"], omega * R, tr_cfg["rho_kg_m3"], tr_cfg["sound_speed_m_s"])
    thrust = tr_cfg.get("thrust_N") or tr_cfg["load_factor"] * rotor.config.vehicle.mass * 9.80665
    out = {"index": spec["index"], "mu": spec["mu"], "mu_z": spec["mu_z"], "pid": os.getpid(),
           "thrust_target_N": float(thrust)}
    moments = (tr_cfg["roll_moment_N_m"], tr_cfg["pitch_moment_N_m"])
    tr, errors = None, []
    # first from a forward-flight guess, then from the trim's own hover guess (both deterministic)
    for guess in (trim_guess(rotor, spec["mu"], spec["mu_z"], thrust, hub.rho), None):
        rotor.reset()
        try:
            tr = trim_rotor(rotor, hub, thrust, moments, tol=tr_cfg["tol"], max_iter=tr_cfg["max_iter"],
                            controls0=guess)
            break
        except (TrimError, RotorDivergence, ValueError) as e:
            errors.append(str(e))
    if tr is None:
        out.update(status="failed", message="trim: " + " | then from the hover guess: ".join(errors),
                   wall_s=time.perf_counter() - t_start)
        return out
    c = tr.controls
    n_rev = rotor.steps_per_rev
    dt = rotor.dpsi / omega
    des = design_multisine(omega, n_rev, ex["revs_per_period"], ex["f_min_rad_s"], ex["f_max_rad_s"],
                           ex["lines_per_input"], spec["amplitudes"], ex["seed"], ex["odd_harmonics"],
                           ex.get("f_knee_rad_s"), ex.get("lines_below_knee", 0))
    n_settle = ex["settle_revs"] * n_rev
    n_win = des.revs * n_rev
    n_steps = n_settle + n_win
    trim_rev = tr.periodic.rev.hub  # (n_rev, 6): loads after steps 1..n_rev of the trimmed revolution
    ratios = [float(v) for v in ex["amplitude_ratios"]]
    Y, coh_all = {}, []
    for scale in ratios:
        rotor.set_state(tr.state)
        rows = _rows(rotor, hub, c, des, n_steps, dt, scale)
        try:
            res = rotor.run_rows(rows, n_steps, dt)
        except (RotorDivergence, ValueError) as e:
            out.update(status="failed", message=f"excitation (amplitude ratio {scale}): {e}",
                       wall_s=time.perf_counter() - t_start, controls=[c.theta0, c.theta1s, c.theta1c])
            return out
        # sample k of the run is after step k + 1 at time (k + 1) dt from the start; same azimuth phase as
        # sample k of the trimmed revolution (the run starts where that revolution ended)
        k = np.arange(n_settle, n_steps)
        t = (k + 1) * dt
        Y[scale] = res.hub[n_settle:] - trim_rev[k % n_rev]
    # one estimate per amplitude (odd parts of the +-pairs; tools.excitation.amplitude_estimates)
    est = amplitude_estimates(Y, ratios)
    H_all, coh_all = [], []
    for b, yb in est:
        Hb, cb = frf_from_run(des, t, yb, b, f_band=ex["f_max_rad_s"])
        H_all.append(Hb)
        coh_all.append(cb)
    paired = [n for n, (b, _) in enumerate(est) if -b in Y]
    if len(paired) >= 2:  # two +-pairs: the cubic intermodulation removed (Richardson, module docstring)
        (i1, i2) = paired[:2]
        H = zero_amplitude_limit(H_all[i1], H_all[i2], est[i1][0], est[i2][0])
        extrapolation = f"zero amplitude from the pairs +-{est[i1][0]:g}, +-{est[i2][0]:g}"
    else:
        H, extrapolation = H_all[0], "none"
    H_all = np.array(H_all)
    scaled = H * np.asarray(spec["amplitudes"])[None, :, None]
    sig = significant_pairs(scaled)
    if len(H_all) > 1:
        lin = [linearity_metrics(H_all[0], Hb, sig) for Hb in H_all[1:]]
        lin_max = max(v["max"] for v in lin)
        lin_frac = max(v["frac_above_5pct"] for v in lin)
    else:
        lin_max, lin_frac = float("nan"), float("nan")
    x0 = np.array([hub.vel[0], hub.vel[1], hub.vel[2], 0.0, 0.0, 0.0, c.theta0, c.theta1s, c.theta1c])
    out.update(status="ok", message="", H=H, H_all=H_all, extrapolation=extrapolation, omega=des.omega, x0=x0,
               f0=tr.periodic.mean.copy(), coherence=np.array(coh_all), significant=sig,
               linearity_max=float(lin_max), linearity_frac_above_5pct=float(lin_frac),
               flapping=np.array(tr.flapping, dtype=float), trim_iterations=int(tr.iterations),
               trim_residual=np.asarray(tr.residual, dtype=float), steps=int(n_steps * len(ratios)),
               wall_s=time.perf_counter() - t_start, controls=[c.theta0, c.theta1s, c.theta1c],
               omega_rotor=float(omega), radius=float(R), period_s=float(des.period))
    return out


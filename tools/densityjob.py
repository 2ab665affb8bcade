"""The air-density correction of one database condition (``helisim build-db``, after its condition job).

The database holds the rotor at one air density rho_db; at another density the ROM scales the aerodynamic
part of its loads by sigma = rho / rho_db (``sim.rotor.rom_step``, item 7). That misses the change of the
blades' Lock number gamma = rho a c R^4 / I_b: on a hingeless rotor the flapping at the same pitches, so
the hub moments, are not proportional to the density (the flap spring (nu^2 - 1) is not large against
gamma / 8). This job measures what the scaling misses with the full model, at the condition's trim:

    F(rho, x) ~ sigma F_db(x) + (1 - sigma) (-m_b acc) + (rho - rho_db) [f0_rho + A0_rho dx[3:9]]

with ``f0_rho`` (6,) from the periodic mean loads at the trim pitches at rho_db and at rho_1 = ratio *
rho_db (a secant over the density range that matters, not a derivative at rho_db), and each column of
``A0_rho`` (6, 6) from the same with one input stepped: the hub rates p, q, r by ``RATE_STEP`` (a steady
rotation of the hub; a hingeless rotor's moments from the body rates are mostly gyroscopic, far from
proportional to the density) and the blade pitches theta0, theta1s, theta1c by ``pitch_step_deg``
(towards the middle of the pitch's range, so a trim near a limit stays inside it); hub-wind = shaft axes
here. 14 periodic solutions of the full rotor per condition. ``-m_b acc`` is the blades' weight and
inertia at the job's specific force (1 g along the shaft), which the ROM does not scale.

``run_density_job(spec) -> dict`` (plain dicts in and out, like ``tools.buildjob.run_job``); the spec
holds the condition job's spec, the trimmed pitches from its result and the ``[density]`` options, so
its cache key changes with any of them.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

__all__ = ["density_spec", "run_density_job"]

RATE_STEP = 0.02
"""[rad/s] The step of the hub rates p, q, r (1.1 deg/s: about 500 N m of hub moment at the Bo-105's
derivatives, well above the periodic solutions' tolerance)."""

TOL = 2e-6
"""Convergence tolerance of the periodic solutions (``sim.rotor.aeroelastic.trim.periodic_state``), ten
times tighter than its default: the correction is a difference of differences of nearly equal loads."""


def density_spec(job_spec: dict, job_result: dict, density: dict) -> dict:
    """The plain-dict density job of a finished condition job (``job_result["status"] == "ok"``)."""
    return {
        "job": job_spec,
        "controls": [float(v) for v in job_result["controls"]],
        "density": {k: density[k] for k in ("ratio", "pitch_step_deg")},
    }


def run_density_job(spec: dict) -> dict:
    """The density correction at one condition (module docstring). Returns ``status`` ("ok" or
    "failed"), ``message``; when ok ``f0_rho`` (6,) [N or N m per kg/m^3], ``A0_rho`` (6, 6) [per rad/s
    (rates) or per rad (pitches) per kg/m^3], ``rho_kg_m3`` (rho_db, rho_1), ``steps`` (6,) of the
    inputs [rad/s, rad] and ``wall_s``."""
    from sim.airframe import blade_mass_properties
    from sim.rotor.aeroelastic.rotor import RotorDivergence
    from sim.rotor.contract import RotorControls
    from tools.buildjob import _rotor, hub_at

    t0 = time.perf_counter()
    job = spec["job"]
    tr = job["trim"]
    rotor = _rotor(job["aircraft"], job["model"], math.radians(tr.get("collective_margin_deg", 0.0)),
                   math.radians(tr.get("cyclic_margin_deg", 0.0)))
    m = rotor.model
    rho_db = float(tr["rho_kg_m3"])
    ratio = float(spec["density"]["ratio"])
    rho1 = ratio * rho_db
    hub0 = hub_at(job["mu"], job["mu_z"], m.omega * m.radius, rho_db, tr["sound_speed_m_s"])
    hub1 = hub0._replace(rho=rho1)
    c0 = np.array(spec["controls"], dtype=float)
    step = math.radians(float(spec["density"]["pitch_step_deg"]))
    steps = np.zeros(3)
    for k, (lo, hi) in enumerate(m.control_range):
        steps[k] = step if c0[k] <= 0.5 * (lo + hi) else -step
    out = {"index": job["index"], "mu": job["mu"], "mu_z": job["mu_z"], "pid": os.getpid(),
           "rho_kg_m3": [rho_db, rho1], "steps": np.r_[np.full(3, RATE_STEP), steps]}

    def mean(hub, c, start):
        # each periodic solution warm-started from the trim's (fixed order: the job is deterministic)
        rotor.set_state(start)
        return np.asarray(rotor.periodic_mean(hub, RotorControls(c[0], c[1], c[2], m.omega), tol=TOL), float)

    def rotating(hub, k):
        om = np.zeros(3)
        om[k] = RATE_STEP
        return hub._replace(omega_b=np.asarray(hub.omega_b, float) + om)

    try:
        rotor.reset()
        f_db = np.asarray(rotor.periodic_mean(hub0, RotorControls(*c0, m.omega), tol=TOL), float)
        s_db = rotor.get_state()
        f_1 = mean(hub1, c0, s_db)
        s_1 = rotor.get_state()
        d_db, d_1 = np.zeros((6, 6)), np.zeros((6, 6))
        for k in range(3):
            d_db[:, k] = (mean(rotating(hub0, k), c0, s_db) - f_db) / RATE_STEP
            d_1[:, k] = (mean(rotating(hub1, k), c0, s_1) - f_1) / RATE_STEP
        for k in range(3):
            ck = c0.copy()
            ck[k] += steps[k]
            d_db[:, 3 + k] = (mean(hub0, ck, s_db) - f_db) / steps[k]
            d_1[:, 3 + k] = (mean(hub1, ck, s_1) - f_1) / steps[k]
    except (RotorDivergence, ValueError) as e:
        out.update(status="failed", message=f"density correction: {e}", wall_s=time.perf_counter() - t0)
        return out
    sig = ratio
    inertia = np.zeros(6)
    inertia[0:3] = -blade_mass_properties(rotor.config).mass * np.asarray(hub0.acc, float)
    d_rho = rho1 - rho_db
    f0_rho = (f_1 - sig * f_db - (1.0 - sig) * inertia) / d_rho
    A0_rho = (d_1 - sig * d_db) / d_rho  # the blade weight does not depend on the rates or the pitches
    out.update(status="ok", message="", f0_rho=f0_rho, A0_rho=A0_rho, f_db=f_db, f_1=f_1,
               wall_s=time.perf_counter() - t0)
    return out

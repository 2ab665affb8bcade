"""``helisim build-db CONFIG``: build the rotor database from the full aeroelastic model.

Pipeline: the sampling plan of the build config (``tools/buildplan.py``) ->
one job per flight condition (``tools/buildjob.py``: rotor trim, multisine excitation of the 9 inputs
with the full model, 0th-harmonic FRFs, linearity check) -> the global b-spline identification of
``rotor_db.fit.fit_global`` over all conditions -> the database file (``rotor_db.store``; provenance:
build config, code version, model version and numerical fingerprint -- ``sim.rotor.model_version`` --,
aircraft, content hash) and next to it a build report
``<name>.report.json`` plus PNG plots ``<name>.tf.png`` (a few transfer functions, sampled vs
identified) and ``<name>.poles.png`` (pole loci).

Distributed engine: the jobs are independent; they run on any ``concurrent.futures.Executor``:
``--workers N`` (default 2) starts a Dask ``LocalCluster(n_workers=N, threads_per_worker=1,
dashboard_address=None)`` with ``NUMBA_NUM_THREADS=1`` in the workers; ``--scheduler tcp://host:port``
uses an existing Dask cluster (its scheduler and workers need this package importable -- the tasks
are ``tools.buildjob.run_job`` -- and the workers a writable numba cache);
``--workers 0`` runs in-process. Each finished job (also a failed trim: deterministic) is cached under
``--cache DIR`` (default ``<out>.cache/``) keyed by its inputs and the model version
(``tools/jobcache.py``), so an interrupted build resumes without recomputing. Before fanning out, a tiny
run of the same model in the driver (``buildjob.warm_up``) compiles or loads the numba cache once, so
workers only read the cache.

The database file is reproducible: it holds no time stamp (``created_utc`` is null; times are in the
report), so rebuilding from the same cache gives the same content hash.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from tools.jobcache import SerialExecutor, make_executor  # noqa: F401 - re-exported (the build's engine)
from tools.jobcache import cached_stage as _cached_stage
from tools.jobcache import fan_out as _fan_out

log = logging.getLogger("helisim.build_db")

__all__ = ["add_arguments", "run", "build", "SerialExecutor", "BuildResult", "fit_config_of",
           "blade_inertia_terms"]

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "rotor_db" / "data" / "bo105_default.toml"
ROOT = Path(__file__).resolve().parent.parent


def add_arguments(parser) -> None:
    parser.add_argument(
        "config", metavar="CONFIG", help="build config TOML (e.g. rotor_db/data/bo105_default.toml)"
    )
    parser.add_argument("--out", metavar="FILE", help="database file (default: [output] file of the config)")
    parser.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="address of an existing Dask scheduler (tcp://host:port), or 'serial'",
    )
    parser.add_argument(
        "--workers", type=int, default=2, help="local Dask workers (default 2; 0 = in-process, no Dask)"
    )
    parser.add_argument("--cache", metavar="DIR", help="job cache directory (default: <out>.cache)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--plan-only",
        action="store_true",
        help="print the sampling plan (mu, mu_z and V kn, shaft angle deg) and exit",
    )
    parser.add_argument("--json", action="store_true", help="print the build summary as JSON")


# ============================================================================ provenance
def code_version() -> str:
    from sim import code_version as _cv

    return _cv()


def blade_inertia_terms(blade_mass: float) -> dict:
    """The fixed A1 entries of ``[identification] blade_inertia`` ({(1, output, input): value}, SI):
    in-plane hub forces X, Y versus in-plane velocity rates u', v' (hub-wind axes) = -m_b I, with
    ``blade_mass`` m_b [kg] the mass of all blades. The full rotor answers a steady in-plane specific force
    (gravity in tilted trimmed flight) like the rigid blade mass; the excitation lines cannot identify it.
    The vertical and all moment entries stay free."""
    from tools.buildplan import INPUT_NAMES, OUTPUT_NAMES

    m = float(blade_mass)
    if not (math.isfinite(m) and m > 0.0):
        raise ValueError(f"blade_inertia_terms: blade mass must be finite and > 0 kg, got {blade_mass!r}")
    X, Y = OUTPUT_NAMES.index("X"), OUTPUT_NAMES.index("Y")
    u, v = INPUT_NAMES.index("u"), INPUT_NAMES.index("v")
    return {(1, X, u): -m, (1, Y, v): -m, (1, X, v): 0.0, (1, Y, u): 0.0}


def nonlinear_conditions(results: dict, ok: list, specs: list, fraction_max: float) -> list[dict]:
    """The finished conditions whose two-amplitude linearity check fails on more than ``fraction_max``
    of their significant pairs (``linearity_frac_above_5pct`` of the job; NaN, a single amplitude, is
    kept): ``[{"index", "mu", "mu_z", "linearity_frac_above_5pct", "linearity_max", "reason"}]``."""
    out = []
    for i in ok:
        frac = float(results[i].get("linearity_frac_above_5pct", float("nan")))
        if frac > fraction_max:
            out.append({"index": i, "mu": specs[i]["mu"], "mu_z": specs[i]["mu_z"],
                        "linearity_frac_above_5pct": frac,
                        "linearity_max": float(results[i].get("linearity_max", float("nan"))),
                        "reason": f"not a linear response: the two excitation amplitudes differ by more "
                                  f"than 5 % of the peak on {100 * frac:.0f} % of the significant pairs "
                                  f"(more than {100 * fraction_max:.0f} %; an unstable trim or a limit "
                                  "cycle)"})
    return out


def fit_config_of(cfg, workers: int = 1, blade_mass: float | None = None):
    """The ``FitConfig`` of a build config's ``[identification]``. With ``blade_inertia = true`` the
    blade mass comes from ``blade_mass`` [kg] or, if None, from the config's aircraft."""
    from rotor_db.fit import FitConfig

    idr = cfg.identification
    fixed = None
    if idr.get("blade_inertia"):
        if blade_mass is None:
            from sim.airframe import blade_mass_properties
            from sim.config.aircraft import load_aircraft

            blade_mass = blade_mass_properties(load_aircraft(cfg.aircraft)).mass
        fixed = blade_inertia_terms(blade_mass)
    return FitConfig(
        orders=tuple(tuple(o) for o in idr["orders"]),
        groups=idr["groups"],
        terms=tuple(idr["terms"]),
        degree=[idr["degree_mu"], idr["degree_mu_z"]],
        breakpoints=[idr["breakpoints_mu"], idr["breakpoints_mu_z"]],
        envelope=np.array([[cfg.mu[0], cfg.mu[-1]], [cfg.mu_z[0], cfg.mu_z[-1]]]),
        penalty_linear=idr["penalty_linear"],
        penalty_poles=idr["penalty_poles"],
        sigma_min=idr["sigma_min_1_s"],
        relative_weight=idr.get("relative_weight", 0.0),
        ridge=idr.get("ridge", 0.0),
        penalty_response=idr.get("penalty_response", 0.0),
        max_nfev=idr["max_nfev"],
        vf_iterations=idr["vf_iterations"],
        workers=max(1, int(workers)),
        fixed_terms=fixed,
        # the blade pitches (theta0, theta1s, theta1c) are the last three inputs (buildplan.INPUT_NAMES)
        trim_inputs=(6, 7, 8) if idr.get("trim_reference") == "consistent" else None,
    )


class BuildResult(dict):
    """The build summary (also written as the report JSON)."""


# ============================================================================ the build
def build(
    config_path,
    out=None,
    workers: int = 2,
    scheduler: str | None = None,
    cache_dir=None,
    progress: bool = True,
) -> BuildResult:
    """Build the database of ``config_path``; returns the summary (see the module docstring)."""
    from rotor_db.fit import FRFData, fit_global
    from sim.config.aircraft import load_aircraft
    from sim.rotor.rom import ROM_INTERFACE, rotor_config_hash
    from tools import buildplan as bp
    from tools.buildjob import job_spec, run_job, warm_up
    from tools.jobcache import JobCache, aircraft_hash, job_code_version, job_key, model_version

    t0 = time.perf_counter()
    cfg = bp.load_build_config(config_path)
    out = Path(out or cfg.output_file or Path(cfg.path).with_suffix(".npz"))
    cache = JobCache(cache_dir or out.with_name(out.name + ".cache"))
    ac = load_aircraft(cfg.aircraft)
    omega_r = ac.main_rotor.omega * ac.main_rotor.radius
    mv, cv, ach = model_version(), job_code_version(), rotor_config_hash(ac)
    points = bp.plan_points(cfg)
    schedule, t_sched = None, 0.0
    if cfg.trim["targets"] == "vehicle":
        ts = time.perf_counter()
        schedule = _trim_schedule(cfg, ac, mv, cache, workers, scheduler, progress)
        t_sched = time.perf_counter() - ts
    specs = [job_spec(cfg, i, m, z, schedule) for i, (m, z) in enumerate(points)]
    keys = [job_key(s, ach, mv, cv) for s in specs]
    results: dict[int, dict] = {}
    for i, k in enumerate(keys):
        r = cache.load(k)
        if r is not None:
            results[i] = r
    n_cached = len(results)
    todo = [i for i in range(len(specs)) if i not in results]
    computed: list[int] = []
    log.info(
        "build-db: %d conditions, %d cached, %d to compute; cache %s",
        len(specs),
        n_cached,
        len(todo),
        cache.dir,
    )

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), initial=n_cached, desc="build-db jobs", unit="job", file=sys.stderr)

    def finish(i, r):
        cache.save(keys[i], r, inputs=specs[i])
        results[i] = r
        computed.append(i)
        if bar is not None:
            bar.update(1)

    engine = "none (all cached)"
    t_warm = 0.0
    if todo:
        # warm the numba cache in the driver with a tiny run of the same model before fanning out
        t_warm = warm_up(specs[todo[0]])
        engine = _fan_out(run_job, specs, todo, finish, workers, scheduler)
    if bar is not None:
        bar.close()
    t_jobs = time.perf_counter() - t0

    # assemble from the cache entries in plan order (identical bytes whether computed now or resumed)
    ok = [i for i in range(len(specs)) if results[i]["status"] == "ok"]
    failed = [
        {"index": i, "mu": specs[i]["mu"], "mu_z": specs[i]["mu_z"], "message": results[i]["message"]}
        for i in range(len(specs))
        if results[i]["status"] != "ok"
    ]
    for f in failed:
        log.warning(
            "build-db: condition %d (mu %.4f, mu_z %.4f) failed: %s",
            f["index"],
            f["mu"],
            f["mu_z"],
            f["message"],
        )
    excluded = nonlinear_conditions(results, ok, specs, cfg.identification["nonlinear_fraction_max"])
    for e in excluded:
        log.warning("build-db: condition %d (mu %.4f, mu_z %.4f) left out of the fit: %s", e["index"],
                    e["mu"], e["mu_z"], e["reason"])
    ok = [i for i in ok if i not in {e["index"] for e in excluded}]
    if len(ok) < 2:
        raise ValueError(
            f"{cfg.path}: only {len(ok)} of {len(specs)} conditions succeeded; cannot identify "
            f"a database (first failure: {failed[0]['message'] if failed else '-'})"
        )
    R = [results[i] for i in ok]
    omega = R[0]["omega"]
    dens, t_dens = None, 0.0
    if cfg.density["enabled"]:
        t2 = time.perf_counter()
        dens = _density_jobs(cfg, specs, results, ok, cache, (ach, mv), workers, scheduler, progress)
        t_dens = time.perf_counter() - t2
    data = FRFData(
        points=points[ok],
        omega=omega,
        H=np.array([r["H"] for r in R]),
        x0=np.array([r["x0"] for r in R]),
        f0=np.array([r["f0"] for r in R]),
        f0_rho=None if dens is None else dens["f0_rho"],
        A0_rho=None if dens is None else dens["A0_rho"],
        param_names=bp.PARAM_NAMES,
        param_units=bp.PARAM_UNITS,
        input_names=bp.INPUT_NAMES,
        input_units=bp.INPUT_UNITS,
        output_names=bp.OUTPUT_NAMES,
        output_units=bp.OUTPUT_UNITS,
    )
    from sim.airframe import blade_mass_properties

    fcfg = fit_config_of(cfg, workers if scheduler is None else 1, blade_mass_properties(ac).mass)
    t1 = time.perf_counter()
    fit = fit_global(data, fcfg)
    t_fit = time.perf_counter() - t1
    db = fit.db
    # timings out of the file (they go to the report): the file must be reproducible bit for bit
    fit_times = {k: db.metrics.pop(k) for k in ("fit_time_s", "init_time_s") if k in db.metrics}
    plan = bp.plan_table(cfg, omega_r)
    from sim.rotor.model_version import fingerprint

    t3 = time.perf_counter()
    model_fp = fingerprint(ac, cfg.model)  # what `helisim db restamp` checks a changed model against
    t_fp = time.perf_counter() - t3
    db.provenance.update(
        {
            "builder": "tools/build_db.py (helisim build-db)",
            "build_config": {"file": Path(cfg.path).name, "contents": cfg.raw},
            "code_version": code_version(),
            "model_version": mv,
            "model_fingerprint": model_fp,
            "job_code_version": cv,
            "rom_interface": ROM_INTERFACE,
            "aircraft": {"name": ac.name, "rotor_config_sha256": ach, "aircraft_sha256": aircraft_hash(ac)},
            "flight_parameters": "hub-wind axes: mu = |v_inplane|/(Omega R), "
            "mu_z = -v_z/(Omega R) (down through the disc)",
            "inputs_frame": "hub-wind shaft axes (x along the in-plane wind), "
            "cyclic pitch referred to that azimuth",
            "omega_rad_s": float(ac.main_rotor.omega),
            "radius_m": float(ac.main_rotor.radius),
            "rho_kg_m3": float(cfg.trim["rho_kg_m3"]),
            "trim_target": (
                "thrust and hub roll/pitch moments (hub-wind axes) of the level-flight vehicle trim with "
                "the full rotor at each condition's mu (tools/trimtargets.py; schedule in trim_schedule)"
                if schedule is not None
                else ("thrust = load_factor * m g" if not cfg.trim.get("thrust_N") else "thrust = thrust_N")
                + ", hub roll/pitch moments from [trim]"
            ),
            "trim_schedule": schedule,
            "plan": plan,
            "failed_conditions": failed,
            "excluded_conditions": excluded,
            "created_utc": None,  # reproducible file: build times are in the report
        }
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    db.save(out)
    from rotor_db.atomic import atomic_write_text
    from rotor_db.store import RotorDatabase

    saved = RotorDatabase.load(out)
    content = json.loads(bytes(np.load(out, allow_pickle=False)["header"].astype(np.uint8)).decode())[
        "content_sha256"
    ]

    # ---------------------------------------------------------------- report
    walls = np.array([results[i]["wall_s"] for i in range(len(specs))])
    Hf = saved.frequency_response(data.points, omega)
    from rotor_db import metrics as M

    Jc = M.cifer_cost(Hf, data.H)  # (L, n_out, n_in)
    sig = np.array([r["significant"] for r in R])
    poles_grid = saved.poles(_grid(cfg, 21))
    report = BuildResult(
        {
            "database": str(out),
            "content_sha256": content,
            "config": cfg.path,
            "jobs": {
                "total": len(specs),
                "cached": n_cached,
                "computed": len(computed),
                "failed": len(failed),
                "computed_indices": sorted(computed),
            },
            "engine": engine,
            "timing_s": {
                "total": time.perf_counter() - t0,
                "jobs": t_jobs,
                "density_jobs": t_dens,
                "trim_schedule": t_sched,
                "warm_up": t_warm,
                "fit": t_fit,
                "fingerprint": t_fp,
                **{f"fit_{k}": v for k, v in fit_times.items()},
                "job_wall_mean": float(walls.mean()),
                "job_wall_max": float(walls.max()),
                "job_wall_sum": float(walls.sum()),
            },
            "fit": {k: v for k, v in db.metrics.items()},
            "J_significant": {
                "J_ave": float(Jc[sig].mean()),
                "J_max": float(Jc[sig].max()),
                "n_pairs": int(sig.sum()),
            },
            "per_condition": [
                {
                    "mu": float(points[i][0]),
                    "mu_z": float(points[i][1]),
                    "J_ave_significant": float(Jc[n][sig[n]].mean()),
                    "linearity_max": results[i]["linearity_max"],
                    "linearity_frac_above_5pct": results[i]["linearity_frac_above_5pct"],
                    "coherence_min": float(np.min(results[i]["coherence"])),
                    "controls_deg": [math.degrees(v) for v in results[i]["controls"]],
                    "wall_s": results[i]["wall_s"],
                }
                for n, i in enumerate(ok)
            ],
            "linearity": {
                "two_amplitude_max": float(np.nanmax([results[i]["linearity_max"] for i in ok])),
                "two_amplitude_frac_above_5pct_max": float(
                    np.nanmax([results[i]["linearity_frac_above_5pct"] for i in ok])
                ),
                "coherence_min": float(min(np.min(results[i]["coherence"]) for i in ok)),
                "note": "two-amplitude check: |H_a - H_b| / peak |H_a| of the pair over significant pairs "
                "(a linear response: <= 5 %); coherence: in-band power on the excited lines",
            },
            "poles": {
                "grid": [21, 21],
                "max_real": float(poles_grid.real.max()),
                "n_unstable": int((poles_grid.real >= 0).sum()),
            },
            "failed": failed,
            "excluded": excluded,
            "trim_targets": schedule,
            "density_correction": None if dens is None else dens["report"],
            "plan": plan,
            "frequencies_rad_s": omega.tolist(),
            "model_version": mv,
            "code_version": code_version(),
        }
    )
    rep_path = out.with_name(out.stem + ".report.json")
    atomic_write_text(rep_path, json.dumps(report, indent=1, default=float))
    try:
        _plots(out, saved, data, cfg)
    except Exception as e:  # noqa: BLE001 - plots are a convenience; the database is already written
        log.warning("build-db: plots failed: %s", e)
    return report


def _trim_schedule(cfg, ac, mv, cache, workers, scheduler, progress) -> dict:
    """The vehicle-trim targets of ``[trim] targets = "vehicle"`` (``tools/trimtargets.py``): one full-model
    vehicle trim per distinct mu of the plan, fanned out and cached like the condition jobs (key: the
    spec, the whole aircraft config, the model and the vehicle-trim code versions; the first trim runs in
    the driver, which warms the rotor's and the airframe's kernels). Returns the schedule
    (``trimtargets.schedule_of``); a failed trim stays cached (deterministic) and raises, naming it."""
    from tools.jobcache import aircraft_hash, job_key, vehicle_trim_code_version
    from tools.trimtargets import run_vehicle_trim, schedule_of, schedule_specs

    tspecs = dict(enumerate(schedule_specs(cfg)))
    ah, tcv = aircraft_hash(ac), vehicle_trim_code_version()
    keys = {i: job_key(s, ah, mv, tcv) for i, s in tspecs.items()}
    done, _, _ = _cached_stage(run_vehicle_trim, tspecs, keys, cache, "trim targets", workers, scheduler,
                               progress, first_in_driver=True)
    try:
        return schedule_of([done[i] for i in range(len(tspecs))])
    except ValueError as e:
        raise ValueError(f"{cfg.path}: {e}") from None


def _density_jobs(cfg, specs, results, ok, cache, versions, workers, scheduler, progress) -> dict:
    """The density correction of every identified condition (``tools/densityjob.py``), cached like the
    condition jobs (key: the job's spec, its trimmed pitches, the [density] options, the model and the
    code versions). Returns ``f0_rho (L_ok, 6)``, ``A0_rho (L_ok, 6, 6)`` (NaN rows where it failed) and a
    report (counts, failures)."""
    from rotor_db.model import N_RHO_IN
    from tools.densityjob import density_spec, run_density_job
    from tools.jobcache import density_code_version, job_key

    ach, mv = versions
    dcv = density_code_version()
    dspecs = {i: density_spec(specs[i], results[i], cfg.density) for i in ok}
    dkeys = {i: job_key(dspecs[i], ach, mv, dcv) for i in ok}
    done, n_cached, n_computed = _cached_stage(run_density_job, dspecs, dkeys, cache, "density", workers,
                                               scheduler, progress)
    L = len(ok)
    f0_rho, A0_rho = np.full((L, 6), np.nan), np.full((L, 6, N_RHO_IN), np.nan)
    failed = []
    for n, i in enumerate(ok):
        r = done[i]
        if r["status"] == "ok":
            f0_rho[n], A0_rho[n] = r["f0_rho"], r["A0_rho"]
        else:
            failed.append({"index": i, "mu": specs[i]["mu"], "mu_z": specs[i]["mu_z"],
                           "message": r["message"]})
            log.warning("build-db: density correction of condition %d failed: %s", i, r["message"])
    if len(failed) == L:
        raise ValueError(f"{cfg.path}: the density correction failed at every condition "
                         f"(first: {failed[0]['message']}); [density] enabled = false builds without it")
    return {
        "f0_rho": f0_rho,
        "A0_rho": A0_rho,
        "report": {"ratio": cfg.density["ratio"], "pitch_step_deg": cfg.density["pitch_step_deg"],
                   "conditions": L, "cached": n_cached, "computed": n_computed, "failed": failed,
                   "wall_sum_s": float(sum(done[i].get("wall_s", 0.0) for i in ok))},
    }


def _grid(cfg, n):
    a = np.linspace(cfg.mu[0], cfg.mu[-1], n)
    b = np.linspace(cfg.mu_z[0], cfg.mu_z[-1], n)
    return np.array([(x, y) for x in a for y in b])


def _plots(out: Path, db, data, cfg) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from rotor_db.atomic import atomic_write

    pairs = [(2, 6, "Z / theta0"), (3, 8, "L / theta1c"), (4, 7, "M / theta1s"), (2, 2, "Z / w")]
    L = data.points.shape[0]
    conds = sorted({0, L // 2, L - 1})
    wd = np.geomspace(data.omega.min(), data.omega.max(), 200)
    fig, axes = plt.subplots(2, len(pairs), figsize=(4 * len(pairs), 6), squeeze=False)
    for c, (o, j, name) in enumerate(pairs):
        for n, l in enumerate(conds):
            col = f"C{n}"
            Hd = db.frequency_response(data.points[l : l + 1], wd)[0, o, j]
            lab = f"mu {data.points[l, 0]:.3f}, mu_z {data.points[l, 1]:.3f}"
            axes[0, c].loglog(wd, np.abs(Hd), col, label=lab)
            axes[0, c].loglog(data.omega[j], np.abs(data.H[l, o, j]), col + "o")
            axes[1, c].semilogx(wd, np.degrees(np.angle(Hd)), col)
            axes[1, c].semilogx(data.omega[j], np.degrees(np.angle(data.H[l, o, j])), col + "o")
        axes[0, c].set_title(f"{name} (line: identified, o: sampled)")
        axes[1, c].set_xlabel("omega [rad/s]")
    axes[0, 0].legend(fontsize=7)
    axes[0, 0].set_ylabel("|H| (SI)")
    axes[1, 0].set_ylabel("phase [deg]")
    fig.tight_layout()
    atomic_write(out.with_name(out.stem + ".tf.png"), lambda f: fig.savefig(f, format="png", dpi=80))
    plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    mus = np.linspace(cfg.mu[0], cfg.mu[-1], 41)
    for n, mz in enumerate(cfg.mu_z):
        P = db.poles(np.column_stack([mus, np.full_like(mus, mz)]))
        ax[0].plot(P.real.ravel(), P.imag.ravel(), ".", ms=2, color=f"C{n % 10}", label=f"mu_z {mz:.3f}")
        for k in range(P.shape[1]):
            ax[1].plot(mus, np.abs(P[:, k]), color=f"C{n % 10}", lw=0.8)
    ax[0].set_xlabel("Re [1/s]")
    ax[0].set_ylabel("Im [rad/s]")
    ax[0].set_title("pole loci over mu (per mu_z)")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel("mu")
    ax[1].set_ylabel("|pole| [rad/s]")
    fig.tight_layout()
    atomic_write(out.with_name(out.stem + ".poles.png"), lambda f: fig.savefig(f, format="png", dpi=80))
    plt.close(fig)


# ============================================================================ CLI
def run(args) -> int:
    from tools import buildplan as bp

    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in ("distributed", "dask"):
        logging.getLogger(name).setLevel(logging.WARNING)
    if args.plan_only:
        from sim.config.aircraft import load_aircraft

        cfg = bp.load_build_config(args.config)
        ac = load_aircraft(cfg.aircraft)
        rows = bp.plan_table(cfg, ac.main_rotor.omega * ac.main_rotor.radius)
        if args.json:
            print(json.dumps(rows, indent=1))
        else:
            print(f"{len(rows)} conditions ({len(cfg.mu)} mu x {len(cfg.mu_z)} mu_z)")
            print(
                f"{'mu':>8} {'mu_z':>8} {'V [kn]':>8} {'alpha_s [deg]':>14} {'in-plane [kn]':>14} "
                f"{'through disc [m/s]':>19}"
            )
            for r in rows:
                print(
                    f"{r['mu']:8.4f} {r['mu_z']:8.4f} {r['speed_kn']:8.2f} {r['shaft_angle_deg']:14.2f} "
                    f"{r['inplane_speed_kn']:14.2f} {r['through_disc_m_s']:19.2f}"
                )
        return 0
    rep = build(
        args.config, args.out, args.workers, args.scheduler, args.cache, progress=not args.no_progress
    )
    if args.json:
        print(
            json.dumps(
                {
                    k: rep[k]
                    for k in (
                        "database",
                        "content_sha256",
                        "jobs",
                        "engine",
                        "timing_s",
                        "fit",
                        "J_significant",
                        "poles",
                        "failed",
                    )
                },
                indent=1,
                default=float,
            )
        )
    else:
        j = rep["jobs"]
        print(
            f"wrote {rep['database']} (sha256 {rep['content_sha256'][:16]}...): {j['total']} conditions, "
            f"{j['computed']} computed, {j['cached']} from cache, {j['failed']} failed; "
            f"J_ave {rep['J_significant']['J_ave']:.1f}, J_max {rep['J_significant']['J_max']:.1f}; "
            f"{rep['timing_s']['total']:.1f} s"
        )
    return 0


if __name__ == "__main__":  # pragma: no cover
    import argparse

    p = argparse.ArgumentParser(prog="build_db")
    add_arguments(p)
    sys.exit(run(p.parse_args()))

"""``helisim validate-db [DB] [--json] [--plots DIR] [--quick]``: the ROM against the full model.

Reproduces the validation of Gori et al. (2014) with our models, for one rotor database file
(default ``rotor_db/data/bo105_default.npz``) and the build config stored in its provenance:

(a) **transfer functions**, sampled (full aeroelastic model, ``tools.buildjob.run_job``) against
    identified (``RotorDatabase.frequency_response``) at the training conditions (the build's job cache
    ``<db>.cache/`` read-only when its entries are there, else recomputed) and at **held-out**
    conditions that are not in the database: 30 kn and 50 kn at shaft angle -7.5 deg (as in Gori et al.
    2014) and mid-cell points of the sampling plan, computed with the DB's own build config and cached in
    ``<db>.validate-cache/`` (``tools.jobcache``), so a rerun is fast. Per set: the CIFER cost
    (``rotor_db.metrics.cifer_cost``) averaged (``J_ave``) and maximised (``J_max``) over the significant
    pairs of every condition (peak within 30 dB of the largest pair of its output row with the inputs
    scaled by their excitation amplitudes, ``tools.excitation.significant_pairs``),
    and the relative error ``||H_id - H_s|| / ||H_s||`` over frequency per significant pair
    (``rel_err``: mean over the pairs and conditions, ``rel_err_max``: the largest); every pair above
    J = 150 (``n_pairs_above``; ``pairs_above``: worst first, with its peak in dB below the largest pair
    of its row);
(b) **pole loci** on a 41 x 41 grid over the envelope: ``n_unstable`` (poles with Re >= 0, counted per
    grid point and pole), ``max_real``, and a smoothness measure: for each pole and each of its real and
    imaginary parts, the largest jump between neighbouring grid points divided by the range of that part
    over the grid (``max_jump_rel``; a locus linear in a parameter gives 1/40 = 0.025, a pole swapping
    identity gives ~1); ``term_sizes``: each pole's own term against its pair (:func:`term_sizes`, poles
    that cancel each other show as terms far larger than the pair);
(c) the 40 kn level flight with the periodic lateral cyclic of 1 deg at 1 rad/s
    (``scenarios/lateral_cyclic_40kn.toml``) flown closed loop with the ROM behind a recording wrapper
    (:class:`RecordingRotor`: every HubMotion and RotorControls given to the rotor), which gives the hub
    motion and blade pitches of the manoeuvre with its airframe motion; then the same hub motion and
    controls prescribed to the full rotor (isolated, started in its periodic steady state at the first
    frame) and to the ROM (reset to its steady state there) -- the method of Gori et al. (2014), whose hub
    motion came "from a flight dynamics solver with lower-order rotor aeroelastic modeling". (Flying the full
    rotor in the loop instead would measure the loop as well: through the explicit rotor-airframe
    coupling its progressing lag mode, (1 + 0.744) Omega = 77 rad/s, grew in closed-loop flight until
    the loop gave the full rotor low-passed body rates, ``sim.loop.RotorRateFilter``; ``full_in_loop``
    reports the in-plane force above 60 rad/s of such a flight window by window, and its growth rate.)
    Hub loads of both low-passed by a zero-phase Butterworth (4th order, ``scipy.signal.sosfiltfilt``)
    with cutoff ``0.5 N_b Omega``
    (half the blade-passage frequency), and per channel NRMSE = RMS(rom - full) / (max - min of the full
    low-passed signal) over the window after the first second (:func:`nrmse`); as a diagnostic also
    with the mean ROM-minus-full difference of the first second (the trim point: the ROM's static gain)
    removed (``nrmse_initial_offset_removed``);
(d) the decelerated descent (``scenarios/decelerated_descent.toml``): the same procedure;
(e) the whole vehicle: ``trim_vehicle`` with the ROM and with the full rotor at 0..140 kn every 20 kn
    (``--quick``: 0, 60, 120 kn); ``trim_rom_vs_full_max_deg`` = the largest absolute difference of the
    controls (theta0, theta1s, theta1c, tail theta0) and attitudes (pitch, roll) [deg] over the speeds,
    at sea level (the database's density); the same at ``TRIM_ALTITUDE_M`` (``trim_altitude``,
    ``trim_rom_vs_full_max_deg_altitude``: the density scaling and correction of the ROM);
    and ``scenarios/accel_decel.toml`` flown closed loop with each rotor: RMS differences of airspeed,
    altitude and attitudes, and ``speed_full_over_rom`` = (loop wall time per simulated second with the
    full rotor) / (the same with the ROM) from these two flights.

The JSON (``--json`` prints it) is always written atomically to ``<DB>.validation.json`` (or ``--out``);
``acceptance`` lists each acceptance criterion of the database (what it measures, where its value is, its
threshold, the value and pass/fail; ``null`` when the part could not be computed). A part that fails records
its error (``errors``) and the others go on. Bad input (missing file, not a database, a database for
another aircraft, rotor configuration or a stale full-model version: ``DatabaseMismatch``) gives a clear
message and exit code 2.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
import traceback
from pathlib import Path

import numpy as np

log = logging.getLogger("helisim.validate_db")

__all__ = [
    "add_arguments",
    "run",
    "validate",
    "open_database",
    "RecordingRotor",
    "lowpass",
    "nrmse",
    "frf_metrics",
    "pole_loci",
    "term_sizes",
    "heldout_points",
    "time_domain",
    "trim_comparison",
    "manoeuvre_comparison",
    "frequency_domain",
    "acceptance",
    "DEFAULT_DATABASE",
    "HUB_CHANNELS",
]

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_DATABASE = ROOT / "rotor_db" / "data" / "bo105_default.npz"
SCENARIOS = ROOT / "scenarios"
HUB_CHANNELS = ("X", "Y", "Z", "L", "M", "N")
GRADED = ("Z", "L", "M")  # thrust = -Z, roll and pitch moments: the graded channels of the acceptance
# the main pairs plotted: (output index, input index, label)
MAIN_PAIRS = (
    (2, 6, "Z / theta0"),
    (3, 8, "L / theta1c"),
    (4, 7, "M / theta1s"),
    (2, 2, "Z / w"),
    (3, 3, "L / p"),
    (4, 4, "M / q"),
)
HELDOUT_SPEEDS_KN = (30.0, 50.0)
HELDOUT_SHAFT_DEG = -7.5
HELDOUT_INDEX0 = 100000  # job-spec indices of held-out jobs (distinct from the plan's 0..L-1)
TRIM_SPEEDS_KN = (0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0)
TRIM_SPEEDS_QUICK_KN = (0.0, 60.0, 120.0)
TRIM_ALTITUDE_M = 2000.0
"""[m] Part (e) trims at sea level (the database's density) and again at this altitude (ISA density
0.82 of sea level): the ROM's density scaling and correction (``sim.rotor.rom_step``, air density)."""
HUB_MOTION_NOTE = "flown closed loop with the ROM, prescribed to both rotors (as in Gori et al. 2014)"
"""How the time-domain cases get their hub motion (``time_domain.<case>.hub_motion`` of the JSON)."""
LOWPASS_ORDER = 4
LOWPASS_FRACTION = 0.5  # cutoff = 0.5 N_b Omega
T_SKIP = 1.0  # [s] NRMSE window starts after the first second


def add_arguments(parser) -> None:
    parser.add_argument(
        "db",
        metavar="DB",
        nargs="?",
        default=None,
        help="rotor database file (default: rotor_db/data/bo105_default.npz)",
    )
    parser.add_argument(
        "--aircraft",
        metavar="NAME|FILE.toml",
        default=None,
        help="validate this aircraft's database (the one its main rotors name) when DB is not given; an "
        "aircraft with several main rotors runs parts a, b and e (c and d fly the Bo-105's manoeuvres) with "
        "its own manoeuvre (scenarios/<aircraft>_doublets.toml)",
    )
    parser.add_argument("--json", action="store_true", help="print the validation JSON")
    parser.add_argument("--plots", metavar="DIR", help="write PNG plots to DIR")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="shorter flights, 3 trim speeds, fewer held-out points, at most 4 training jobs recomputed",
    )
    parser.add_argument("--out", metavar="FILE", help="validation JSON (default: <DB>.validation.json)")
    parser.add_argument(
        "--build-cache", metavar="DIR", help="the build's job cache (default: <DB>.cache; read only)"
    )
    parser.add_argument(
        "--cache", metavar="DIR", help="cache of the held-out/recomputed jobs (default: <DB>.validate-cache)"
    )
    parser.add_argument(
        "--parts",
        default="a,b,c,d,e",
        help="comma-separated parts to run: a (transfer functions), b (poles), c (lateral cyclic), "
        "d (decelerated descent), e (whole vehicle); default all",
    )


# ============================================================================ the database
class Context:
    """What every part needs: the database, its build config (from the provenance), the aircraft."""

    def __init__(self, path, db, cfg, aircraft, content_sha256, build_cache, cache):
        self.path = Path(path)
        self.db = db
        self.cfg = cfg
        self.aircraft = aircraft
        self.content_sha256 = content_sha256
        self.build_cache = Path(build_cache)
        self.cache = Path(cache)
        self.omega_r = float(aircraft.main_rotor.omega * aircraft.main_rotor.radius)

    def rom(self):
        from sim.loop import make_rotor

        # the ROM exactly as the flight loop builds it (its defaults), on this database
        return make_rotor("rom", self.aircraft, database=self.path)


def open_database(path, build_cache=None, cache=None) -> Context:
    """Load and check ``path`` as a ROM database of the shipped aircraft and the current full model.

    Raises ``FileNotFoundError`` (missing file) or ``ValueError`` (not a database, corrupt, another
    aircraft or rotor configuration, stale model version -- ``sim.rotor.rom.DatabaseMismatch`` -- or no
    build config in the provenance), each naming the file and what is wrong."""
    from rotor_db.store import RotorDatabase
    from sim.config.aircraft import load_aircraft
    from sim.rotor.rom import RomRotor
    from tools.buildplan import build_config_from_raw

    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"{path}: no such rotor database file (build one with `helisim build-db "
            f"rotor_db/data/bo105_default.toml`)"
        )
    db = RotorDatabase.load(path)
    bc = (db.provenance or {}).get("build_config") or {}
    if not isinstance(bc, dict) or not isinstance(bc.get("contents"), dict):
        raise ValueError(
            f"{path}: the provenance has no build config (provenance['build_config']['contents']): "
            f"not a database built by `helisim build-db`; cannot recompute its conditions"
        )
    cfg = build_config_from_raw(bc["contents"], path.with_name(str(bc.get("file") or "build_config.toml")))
    ac = load_aircraft(cfg.aircraft)
    RomRotor(path, config=ac)  # aircraft, rotor configuration, ROM interface, model version (names the file)
    with np.load(path, allow_pickle=False) as z:
        hdr = json.loads(bytes(z["header"].astype(np.uint8)).decode())
    return Context(
        path,
        db,
        cfg,
        ac,
        hdr.get("content_sha256"),
        build_cache or path.with_name(path.name + ".cache"),
        cache or path.with_name(path.name + ".validate-cache"),
    )


# ============================================================================ metrics
def lowpass(x: np.ndarray, dt: float, cutoff: float, order: int = LOWPASS_ORDER) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``x`` (n, ...) along axis 0, sample time ``dt`` [s], cutoff
    ``cutoff`` [rad/s] (``scipy.signal.butter`` + ``sosfiltfilt``: the magnitude response is squared,
    no phase shift)."""
    from scipy.signal import butter, sosfiltfilt

    fs = 1.0 / dt
    fc = cutoff / (2.0 * math.pi)
    if not 0.0 < fc < 0.5 * fs:
        raise ValueError(f"lowpass: cutoff {cutoff:g} rad/s must be in (0, Nyquist = {math.pi * fs:g} rad/s)")
    sos = butter(order, fc, btype="low", fs=fs, output="sos")
    x = np.asarray(x, dtype=float)
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def nrmse(full: np.ndarray, rom: np.ndarray, t: np.ndarray, t_skip: float = T_SKIP) -> dict:
    """Per channel (columns of ``full``, ``rom`` (n, n_ch)) over the samples with ``t > t_skip``:
    ``nrmse`` = RMS(rom - full) / (max - min of full), ``rms`` = RMS(rom - full) (units of the channel),
    ``range`` = max - min of full, ``tic`` = Theil's inequality coefficient
    RMS(rom - full) / (RMS(rom) + RMS(full)). A channel whose full signal is constant gets nrmse = inf
    (or 0 if the error is 0 too)."""
    full = np.atleast_2d(np.asarray(full, dtype=float).T).T
    rom = np.atleast_2d(np.asarray(rom, dtype=float).T).T
    w = np.asarray(t) > t_skip
    if w.sum() < 2:
        raise ValueError(f"nrmse: fewer than 2 samples after t = {t_skip} s")
    e = rom[w] - full[w]
    rms = np.sqrt(np.mean(e**2, axis=0))
    rng = np.ptp(full[w], axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        nr = np.where(rng > 0, rms / np.where(rng > 0, rng, 1.0), np.where(rms > 0, np.inf, 0.0))
        den = np.sqrt(np.mean(rom[w] ** 2, axis=0)) + np.sqrt(np.mean(full[w] ** 2, axis=0))
        tic = np.where(den > 0, rms / np.where(den > 0, den, 1.0), 0.0)
    return {"nrmse": nr, "rms": rms, "range": rng, "tic": tic}


J_PAIR_LIMIT = 150.0
"""Acceptance: no significant held-out pair above this CIFER cost (``n_pairs_above``, ``pairs_above``)."""


def frf_metrics(H_id: np.ndarray, H: np.ndarray, significant: np.ndarray) -> dict:
    """Metrics of identified ``H_id`` against sampled ``H`` (L, n_out, n_in, n_f) over the significant
    pairs ``significant`` (L, n_out, n_in) bool: J_ave, J_max (CIFER cost per pair), rel_err (mean of the
    per-pair relative error over frequency), rel_err_max, the worst pair, per condition J_ave, and the
    number of pairs above ``J_PAIR_LIMIT`` (``n_pairs_above``)."""
    from rotor_db.metrics import cifer_cost, relative_error

    sig = np.asarray(significant, dtype=bool)
    J = cifer_cost(H_id, H)
    eps = relative_error(H_id, H)
    if not sig.any():
        raise ValueError("frf_metrics: no significant pair")
    k = np.argwhere(sig)[int(np.argmax(J[sig]))]
    return {
        "J_ave": float(J[sig].mean()),
        "J_max": float(J[sig].max()),
        "rel_err": float(eps[sig].mean()),
        "rel_err_max": float(eps[sig].max()),
        "n_conditions": int(J.shape[0]),
        "n_pairs": int(sig.sum()),
        "n_pairs_above": int((J[sig] > J_PAIR_LIMIT).sum()),
        "worst": {
            "condition": int(k[0]),
            "output": HUB_CHANNELS[k[1]] if J.shape[1] == 6 else int(k[1]),
            "input": int(k[2]),
            "J": float(J[tuple(k)]),
        },
        "J_ave_per_condition": [
            float(J[n][sig[n]].mean()) if sig[n].any() else None for n in range(J.shape[0])
        ],
        "_J": J,
        "_eps": eps,
    }


def gated_metrics(H_id, H, significant, gamma2, gamma2_min: float | None = None) -> dict:
    """CIFER's cost as defined for measured data (``rotor_db.metrics.cifer_cost_gated``): each frequency
    point weighted by W_gamma of its linearity coherence ``gamma2`` (L, n_out, n_in, n_f) and only the
    points with gamma^2 >= ``gamma2_min`` (default ``rotor_db.metrics.GAMMA2_MIN``, docs/identification.md)
    taken, over the significant pairs. Returns J_ave, J_max, the worst pair, the points used
    and the pairs left with none."""
    from rotor_db.metrics import GAMMA2_MIN, cifer_cost_gated

    g2min = GAMMA2_MIN if gamma2_min is None else float(gamma2_min)
    sig = np.asarray(significant, dtype=bool)
    J, n = cifer_cost_gated(H_id, H, gamma2, g2min)
    has = sig & (n > 0)
    if not has.any():
        raise ValueError("gated_metrics: no significant pair has a coherent frequency point")
    Jv = np.where(has, J, -np.inf)
    k = np.unravel_index(int(np.argmax(Jv)), J.shape)
    n_f = np.asarray(H).shape[-1]
    return {
        "gamma2_min": g2min,
        "J_ave": float(J[has].mean()),
        "J_max": float(J[has].max()),
        "n_pairs": int(has.sum()),
        "pairs_without_coherent_points": int((sig & (n == 0)).sum()),
        "points_used_fraction": float(n[sig].sum() / (sig.sum() * n_f)),
        "worst": {"condition": int(k[0]), "output": HUB_CHANNELS[k[1]] if J.shape[1] == 6 else int(k[1]),
                  "input": int(k[2]), "J": float(J[k]), "points_used": int(n[k])},
    }


def _linearity_coherence(results: list, cfg) -> np.ndarray | None:
    """(L, 6, 9, n_f) linearity coherence of the jobs' two-amplitude responses (``H_all[0]`` at the first
    amplitude ratio a, from the antisymmetric pair when there is one, ``H_all[1]`` at the next ratio b);
    None when a job has a single amplitude."""
    from rotor_db.metrics import amplitude_coherence

    ratios = [float(v) for v in cfg.excitation["amplitude_ratios"]]
    a = ratios[0]
    others = [r for r in ratios[1:] if r != -a]
    if not others or any(len(r.get("H_all", ())) < 2 for r in results):
        return None
    return np.array([amplitude_coherence(r["H_all"][0], r["H_all"][1], a, others[0]) for r in results])


# ============================================================================ (a) transfer functions
def heldout_points(cfg, omega_r: float, envelope: np.ndarray, n_mid: int = 4):
    """Held-out (mu, mu_z) points with their labels: 30 and 50 kn at shaft angle -7.5 deg (level flight
    with the hub-wind parameters of ``tools.buildplan.flight_to_steady``: mu = V cos a / (Omega R),
    mu_z = -V sin a / (Omega R)), then ``n_mid`` midpoints of plan cells spread along the diagonal of
    the plan. Returns (points (n, 2), labels, skipped) where skipped lists those outside the envelope."""
    from tools.buildplan import KN

    pts, labels, skipped = [], [], []
    a = math.radians(HELDOUT_SHAFT_DEG)
    for v in HELDOUT_SPEEDS_KN:
        V = v * KN
        pts.append((V * math.cos(a) / omega_r, -V * math.sin(a) / omega_r))
        labels.append(f"{v:g} kn, shaft {HELDOUT_SHAFT_DEG:g} deg")
    mu, mz = np.asarray(cfg.mu), np.asarray(cfg.mu_z)
    if n_mid > 0:
        ii = np.unique(np.round(np.linspace(0, len(mu) - 2, n_mid)).astype(int))
        jj = np.round(np.linspace(0, len(mz) - 2, len(ii))).astype(int)
        if len(ii) > 1:  # spread over mu_z too: the mu_z cells rotated by half (a Latin-square pattern)
            jj = np.roll(jj, len(jj) // 2)
        for i, j in zip(ii, jj, strict=True):
            pts.append((0.5 * (mu[i] + mu[i + 1]), 0.5 * (mz[j] + mz[j + 1])))
            labels.append(f"mid-cell mu {pts[-1][0]:.4f}, mu_z {pts[-1][1]:.4f}")
    keep_p, keep_l = [], []
    for p, lab in zip(pts, labels, strict=True):
        inside = all(envelope[d, 0] - 1e-12 <= p[d] <= envelope[d, 1] + 1e-12 for d in range(2))
        if inside:
            keep_p.append(p)
            keep_l.append(lab)
        else:
            skipped.append(
                {"label": lab, "mu": p[0], "mu_z": p[1], "reason": "outside the database envelope"}
            )
    return np.array(keep_p, dtype=float).reshape(-1, 2), keep_l, skipped


def _run_jobs(specs, caches, store, max_compute=None):
    """Results of the job ``specs``: from the first of ``caches`` (list of (JobCache, key function))
    that has them, else computed with ``run_job`` (at most ``max_compute``) and saved in ``store``
    (JobCache, key function). Returns (results list with None for skipped, sources list)."""
    from tools.buildjob import run_job, warm_up

    results, sources, todo = [], [], []
    for n, s in enumerate(specs):
        r, src = None, None
        for c, keyf, name in caches:
            r = c.load(keyf(s))
            if r is not None:
                src = name
                break
        results.append(r)
        sources.append(src)
        if r is None:
            todo.append(n)
    if max_compute is not None:
        todo = todo[:max_compute]
    if todo:
        warm_up(specs[todo[0]])
    for n in todo:
        log.info(
            "validate-db: computing condition mu %.4f, mu_z %.4f with the full model",
            specs[n]["mu"],
            specs[n]["mu_z"],
        )
        r = run_job(specs[n])
        c, keyf = store
        c.save(keyf(specs[n]), r, inputs=specs[n])
        results[n] = r
        sources[n] = "computed"
    return results, sources


def frequency_domain(
    ctx: Context,
    quick: bool = False,
    n_mid: int | None = None,
    max_train_compute: int | None = None,
    plots=None,
) -> dict:
    """Part (a): ``{"training": metrics, "heldout": metrics}`` (see the module docstring)."""
    from sim.rotor.rom import rotor_config_hash
    from tools import buildplan as bp
    from tools.buildjob import job_spec
    from tools.excitation import significant_pairs
    from tools.jobcache import JobCache, job_code_version, job_key, model_version

    cfg, db, prov = ctx.cfg, ctx.db, ctx.db.provenance
    ach = rotor_config_hash(ctx.aircraft)
    mv, cv = model_version(), job_code_version()
    store = JobCache(ctx.cache)
    key_now = lambda s: job_key(s, ach, mv, cv)  # noqa: E731
    caches = []
    if ctx.build_cache.is_dir():
        from sim.rotor.model_version import build_model_version

        # the build's cache is keyed by the model version it was built with (before any re-stamp)
        bmv, bcv = build_model_version(prov) or mv, prov.get("job_code_version", cv)
        caches.append(
            (JobCache(ctx.build_cache, readonly=True), lambda s: job_key(s, ach, bmv, bcv), "build cache")
        )
    caches.append((store, key_now, "validate cache"))
    amps = np.asarray(cfg.amplitudes)
    out = {}

    def evaluate(name, specs, labels, max_compute):
        res, src = _run_jobs(specs, caches, (store, key_now), max_compute)
        ok = [n for n, r in enumerate(res) if r is not None and r.get("status") == "ok"]
        failed = [
            {"label": labels[n], "message": res[n].get("message")}
            for n, r in enumerate(res)
            if r is not None and r.get("status") != "ok"
        ]
        missing = [labels[n] for n, r in enumerate(res) if r is None]
        if not ok:
            raise ValueError(f"{name}: no condition available (failed {failed}, not computed {missing})")
        pts = np.array([[specs[n]["mu"], specs[n]["mu_z"]] for n in ok])
        H = np.array([res[n]["H"] for n in ok])
        om = res[ok[0]]["omega"]
        # the job's own significant pairs (as the build report), else recomputed the same way
        sig = np.array(
            [
                np.asarray(res[n]["significant"], dtype=bool)
                if "significant" in res[n]
                else significant_pairs(res[n]["H"] * amps[None, :, None])
                for n in ok
            ]
        )
        Hid = db.frequency_response(pts, om)
        m = frf_metrics(Hid, H, sig)
        J = m.pop("_J")
        m.pop("_eps")
        g2 = _linearity_coherence([res[n] for n in ok], cfg)
        if g2 is not None:
            m["coherence_gated"] = gated_metrics(Hid, H, sig, g2)
            worst = m["coherence_gated"]["worst"]
            worst["condition"] = labels[ok[worst["condition"]]]
        m["conditions"] = [
            {
                "label": labels[n],
                "mu": specs[n]["mu"],
                "mu_z": specs[n]["mu_z"],
                "speed_kn": bp.flight_to_steady(specs[n]["mu"], specs[n]["mu_z"], ctx.omega_r)[0] / bp.KN,
                "shaft_angle_deg": math.degrees(
                    bp.flight_to_steady(specs[n]["mu"], specs[n]["mu_z"], ctx.omega_r)[1]
                ),
                "source": src[n],
                "J_ave": m["J_ave_per_condition"][i],
                "J_max": float(J[i][sig[i]].max()),
            }
            for i, n in enumerate(ok)
        ]
        # every pair above the limit, worst first, with its size against the largest pair of its row
        Hs = np.abs(H) * amps[None, None, :, None]
        peak = Hs.max(axis=3)
        row = np.maximum(peak.max(axis=2, keepdims=True), 1e-300)
        peak_db = 20.0 * np.log10(np.maximum(peak, 1e-300) / row)
        above = sorted((tuple(k) for k in np.argwhere(sig & (J > J_PAIR_LIMIT))), key=lambda k: -J[k])
        m["pairs_above"] = [
            {"condition": labels[ok[k[0]]], "output": HUB_CHANNELS[k[1]], "input": bp.INPUT_NAMES[k[2]],
             "J": float(J[k]), "peak_db_below_row": float(peak_db[k])}
            for k in above
        ]
        m["worst"]["condition"] = labels[ok[m["worst"]["condition"]]]
        m["worst"]["input"] = bp.INPUT_NAMES[m["worst"]["input"]]
        m["failed"] = failed
        m["not_computed"] = missing
        m["sources"] = {s: src.count(s) for s in set(src) if s is not None}
        m["_plot"] = (pts, om, H, [labels[n] for n in ok])
        return m

    points = bp.plan_points(cfg)
    failed_idx = {f.get("index") for f in prov.get("failed_conditions", []) or []}
    # conditions the build left out of the fit (not a linear response: build_db.nonlinear_conditions)
    excluded = list(prov.get("excluded_conditions", []) or [])
    failed_idx |= {e.get("index") for e in excluded}
    schedule = prov.get("trim_schedule")  # the vehicle-trim targets of the build (None: fixed targets)
    tspecs = [job_spec(cfg, i, m, z, schedule) for i, (m, z) in enumerate(points) if i not in failed_idx]
    tlabels = [f"training mu {s['mu']:.4f}, mu_z {s['mu_z']:.4f}" for s in tspecs]
    if max_train_compute is None and quick:
        max_train_compute = 4
    errors = {}
    try:
        out["training"] = evaluate("training", tspecs, tlabels, max_train_compute)
        out["training"]["excluded"] = excluded
    except Exception as e:  # noqa: BLE001 - one set failing must not lose the other
        errors["training"] = _err(e)
    hp, hl, skipped = heldout_points(
        cfg, ctx.omega_r, db.envelope, n_mid=(2 if quick else 4) if n_mid is None else n_mid
    )
    hspecs = [job_spec(cfg, HELDOUT_INDEX0 + n, m, z, schedule) for n, (m, z) in enumerate(hp)]
    try:
        out["heldout"] = evaluate("heldout", hspecs, hl, None)
        out["heldout"]["skipped"] = skipped
    except Exception as e:  # noqa: BLE001
        errors["heldout"] = _err(e)
    if plots is not None:
        for name in ("training", "heldout"):
            if name in out:
                try:
                    _plot_tf(Path(plots) / f"tf_{name}.png", db, out[name]["_plot"], name)
                except Exception as e:  # noqa: BLE001 - plots are a convenience
                    errors[f"plot_tf_{name}"] = _err(e)
    for name in ("training", "heldout"):
        if name in out:
            out[name].pop("_plot", None)
    out["errors"] = errors
    return out


# ============================================================================ (b) poles
def pole_loci(db, n: int = 41, plots=None) -> dict:
    """Part (b): poles on an ``n`` x ``n`` grid over the envelope (see the module docstring)."""
    from rotor_db.metrics import pole_locus_smoothness

    env = db.envelope
    mus = np.linspace(env[0, 0], env[0, 1], n)
    mzs = np.linspace(env[1, 0], env[1, 1], n)
    pts = np.array([(m, z) for m in mus for z in mzs])
    P = np.asarray(db.poles(pts)).reshape(n, n, -1)
    jumps = []
    for k in range(P.shape[2]):
        for part, X in (("real", P[:, :, k].real), ("imag", P[:, :, k].imag)):
            rng = float(np.ptp(X))
            if rng <= 1e-9 * max(1.0, float(np.abs(X).max())):
                continue  # constant (a real pole's imaginary part)
            best = None
            for ax in (0, 1):
                D = np.abs(np.diff(X, axis=ax))
                i, j = np.unravel_index(int(np.argmax(D)), D.shape)
                if best is None or D[i, j] > best[0]:
                    b = (i + 1, j) if ax == 0 else (i, j + 1)
                    best = (float(D[i, j]), (int(i), int(j)), b)
            d, a, b = best
            jumps.append(
                {
                    "pole": k,
                    "part": part,
                    "max_jump": d,
                    "range": rng,
                    "rel": d / rng,
                    "between": [[float(mus[a[0]]), float(mzs[a[1]])], [float(mus[b[0]]), float(mzs[b[1]])]],
                }
            )
    jumps.sort(key=lambda j: -j["rel"])
    # continuity: refine the largest jumps 16-fold; a continuous locus spreads the jump over the
    # sub-steps (ratio ~1 for a locally linear one), a discontinuity keeps it in one (ratio 16)
    n_ref = 16
    cont = 0.0
    for jmp in jumps[:8]:
        (m0, z0), (m1, z1) = jmp["between"]
        s_ = np.linspace(0.0, 1.0, n_ref + 1)
        Pr = np.asarray(db.poles(np.column_stack([m0 + s_ * (m1 - m0), z0 + s_ * (z1 - z0)])))[:, jmp["pole"]]
        Xr = Pr.real if jmp["part"] == "real" else Pr.imag
        jmp["refined_ratio"] = float(np.abs(np.diff(Xr)).max() * n_ref / max(jmp["max_jump"], 1e-300))
        cont = max(cont, jmp["refined_ratio"])
    worst = jumps[0] if jumps else None
    out = {
        "grid": [n, n],
        "n_poles": int(P.shape[2]),
        "n_unstable": int((P.real >= 0.0).sum()),
        "n_unstable_points": int((P.real >= 0.0).any(axis=2).sum()),
        "max_real": float(P.real.max()),
        "min_real": float(P.real.min()),
        "max_abs": float(np.abs(P).max()),
        "max_jump_rel": worst["rel"] if worst else 0.0,
        "worst_jump": worst,
        "continuity_ratio": cont,
        "largest_jumps": jumps[:8],
        "smoothness": pole_locus_smoothness(P),
        "envelope": env.tolist(),
        "term_sizes": term_sizes(db),
    }
    if plots is not None:
        try:
            _plot_poles(Path(plots) / "poles.png", mus, mzs, P)
        except Exception as e:  # noqa: BLE001
            out["plot_error"] = _err(e)
    return out


TERM_RATIO_FLAG = 30.0
"""``term_sizes``: pairs whose largest single pole term exceeds this many times the pair's RMS are counted."""


def term_sizes(db, n_mu: int = 34, n_mu_z: int = 21, omega=None, chunk: int = 64) -> dict:
    """The size of each pole's own term against its pair (``rotor_db.model.pole_terms``), on an
    ``n_mu`` x ``n_mu_z`` grid over the envelope at ``omega`` [rad/s] (default 24 log-spaced lines from
    0.3 to 40): per pair, the largest |term| of one pole (or pair of poles) over the grid and the
    frequencies, divided by the pair's RMS |H| over the same points. A ratio far above a few means poles
    that cancel each other (e.g. two nearly coincident real poles with opposite residues): exact at the
    samples, not between them. Returns ``max_over_rms``, ``median_over_rms``, the worst pair,
    ``n_pairs_above`` (ratio > ``TERM_RATIO_FLAG``), the grid and the frequency range."""
    env = db.envelope
    om = np.geomspace(0.3, 40.0, 24) if omega is None else np.asarray(omega, dtype=float)
    pts = np.array([(m, z) for m in np.linspace(*env[0], n_mu) for z in np.linspace(*env[1], n_mu_z)])
    st = db.structure
    ss = np.zeros((st.n_outputs, st.n_inputs))
    big = np.zeros((st.n_outputs, st.n_inputs))
    for c0 in range(0, len(pts), chunk):
        pc = pts[c0 : c0 + chunk]
        ss += (np.abs(db.frequency_response(pc, om)) ** 2).sum(axis=(0, 3))
        T, blk_in = db.pole_terms(pc, np.tile(om, (st.n_inputs, 1)))
        A = np.abs(T).max(axis=(0, 3))  # (n_out, n_blocks)
        for j in range(st.n_inputs):
            if np.any(blk_in == j):
                big[:, j] = np.maximum(big[:, j], A[:, blk_in == j].max(axis=1))
    rms = np.sqrt(ss / (len(pts) * om.size))
    ratio = big / np.where(rms > 0, rms, np.inf)
    o, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return {
        "max_over_rms": float(ratio.max()),
        "median_over_rms": float(np.median(ratio)),
        "worst": {"output": db.output_names[o], "input": db.input_names[i], "ratio": float(ratio[o, i])},
        "n_pairs_above": int((ratio > TERM_RATIO_FLAG).sum()),
        "flag": TERM_RATIO_FLAG,
        "grid": [int(n_mu), int(n_mu_z)],
        "omega_rad_s": [float(om.min()), float(om.max()), int(om.size)],
    }


# ============================================================================ (c), (d) time domain
class RecordingRotor:
    """The rotor contract by delegation to ``rotor``, recording (while :attr:`recording`) every
    ``step``: the HubMotion and RotorControls given (copies), dt, and the loads returned. Also passes
    ``get_state``/``set_state`` and ``periodic_mean``'s tolerances through, so the vehicle trim treats it
    exactly as the wrapped rotor. Given to the flight loop (``rotor_model``) it flies the wrapped rotor
    (:attr:`kernel_model`) and records the frames from the loop's trace of it (:meth:`record_trace`)."""

    def __init__(self, rotor):
        self.rotor = rotor
        self.recording = False
        self.clear()

    def clear(self) -> None:
        self.hubs, self.controls, self.dts, self.returned = [], [], [], []

    def start(self) -> None:
        self.clear()
        self.recording = True

    @property
    def kernel_model(self):
        """The rotor the compiled flight loop steps (this wrapper watches it through :meth:`record_trace`)."""
        return self.rotor

    def record_trace(self, trace, dt: float) -> None:
        """The frames of a flight's trace of the wrapped rotor (``sim.core.rotors.N_TRACE`` columns per frame:
        hub motion, pitches, rotor speed, loads returned), while recording."""
        if not self.recording:
            return
        from sim.rotorset import trace_hubs

        hubs, ctls, loads = trace_hubs(trace)
        self.hubs += hubs
        self.controls += ctls
        self.dts += [float(dt)] * len(hubs)
        self.returned += [np.array(f) for f in loads]

    # -- contract
    @property
    def n_states(self) -> int:
        return self.rotor.n_states

    def reset(self, trim_state=None) -> None:
        self.rotor.reset(trim_state)

    def step(self, hub, controls, dt: float) -> np.ndarray:
        return self.rotor.step(hub, controls, dt)

    @property
    def loads(self) -> np.ndarray:
        return self.rotor.loads

    @property
    def state_channels(self):
        return self.rotor.state_channels

    def state_values(self) -> np.ndarray:
        return self.rotor.state_values()

    def periodic_mean(self, hub, controls, tol: float = 2e-5, per_tol: float | None = None) -> np.ndarray:
        return self.rotor.periodic_mean(hub, controls, tol=tol, per_tol=per_tol)

    @property
    def torque(self) -> float:
        return self.rotor.torque

    @property
    def power(self) -> float:
        return self.rotor.power

    @property
    def hub_load_names(self):
        return self.rotor.hub_load_names

    # -- warm starts of a time-marching rotor (absent, as for the ROM, when the wrapped rotor has none:
    # the loop asks hasattr(rotor, "get_state"))
    @property
    def get_state(self):
        return self.rotor.get_state

    @property
    def set_state(self):
        return self.rotor.set_state


def compare_loads(ctx: Context, hubs, controls, full_loads, dt: float, t_skip: float = T_SKIP) -> dict:
    """Replay ``hubs``/``controls`` through the ROM (reset to its steady state at the first frame) and
    compare its hub loads with ``full_loads`` (n, 6), both low-passed (see the module docstring)."""
    from sim.rotor.rom import fly_history

    rom = ctx.rom()
    rom.reset((hubs[0], controls[0]))
    fl = fly_history(rom, hubs, controls, dt)
    full = np.asarray(full_loads, dtype=float)
    t = fl["t"]
    mr = ctx.aircraft.main_rotor
    cutoff = LOWPASS_FRACTION * mr.blades * mr.omega
    full_lp = lowpass(full, dt, cutoff)
    rom_lp = lowpass(fl["loads"], dt, cutoff)
    m = nrmse(full_lp, rom_lp, t, t_skip)
    # diagnostic: the steady difference at the start (trim point: the ROM's static gain) removed
    first = t <= t_skip
    off = (rom_lp[first] - full_lp[first]).mean(axis=0) if first.any() else np.zeros(6)
    m_off = nrmse(full_lp, rom_lp - off, t, t_skip)
    out = {
        "nrmse": {c: float(m["nrmse"][i]) for i, c in enumerate(HUB_CHANNELS)},
        "rms_error": {c: float(m["rms"][i]) for i, c in enumerate(HUB_CHANNELS)},
        "range_full": {c: float(m["range"][i]) for i, c in enumerate(HUB_CHANNELS)},
        "tic": {c: float(m["tic"][i]) for i, c in enumerate(HUB_CHANNELS)},
        "initial_offset": {c: float(off[i]) for i, c in enumerate(HUB_CHANNELS)},
        "nrmse_initial_offset_removed": {c: float(m_off["nrmse"][i]) for i, c in enumerate(HUB_CHANNELS)},
        "graded_max_nrmse": float(max(m["nrmse"][HUB_CHANNELS.index(c)] for c in GRADED)),
        "frames": int(len(t)),
        "duration_s": float(t[-1]),
        "rom_out_of_envelope_frac": float(np.mean(fl["out_of_envelope"])),
        "lowpass": {
            "kind": f"zero-phase Butterworth order {LOWPASS_ORDER} (sosfiltfilt)",
            "cutoff_rad_s": float(cutoff),
            "cutoff_per_rev": LOWPASS_FRACTION * mr.blades,
            "window_s": [t_skip, float(t[-1])],
        },
        "_series": (t, full, full_lp, fl["loads"], rom_lp),
    }
    return out


def time_domain(
    ctx: Context, scenario, duration: float | None = None, plots=None, name: str | None = None
) -> dict:
    """Parts (c)/(d): fly ``scenario`` (path) with the ROM behind :class:`RecordingRotor`, prescribe the
    recorded hub motion and controls to the isolated full rotor and to the ROM, compare (see the module
    docstring). ``duration`` shortens the flight [s]."""
    from sim.loop import Flight, FlightDiverged, make_rotor
    from sim.scenario import load_scenario

    sc = load_scenario(scenario)
    rec = RecordingRotor(ctx.rom())
    t0 = time.perf_counter()
    fl = Flight(sc, rotor="rom", rotor_model=rec, duration=duration)
    t_trim = time.perf_counter() - t0
    rec.start()
    flight_error = None
    try:
        res = fl.run()
        summary = res.summary
    except FlightDiverged as e:
        flight_error, summary = str(e), e.result.summary
    rec.recording = False
    if len(rec.hubs) < 10:
        raise ValueError(f"{sc.name}: only {len(rec.hubs)} frames flown ({flight_error})")
    if len(set(rec.dts)) != 1:
        raise ValueError(f"{sc.name}: the frames have different lengths {sorted(set(rec.dts))[:3]}")
    dt = rec.dts[0]
    full = make_rotor("full", ctx.aircraft)
    full.reset()
    t1 = time.perf_counter()
    full.periodic_mean(rec.hubs[0], rec.controls[0])  # leaves it in the periodic steady state
    full_loads = np.array([full.step(h, c, dt) for h, c in zip(rec.hubs, rec.controls, strict=True)])
    t_full = time.perf_counter() - t1
    out = compare_loads(ctx, rec.hubs, rec.controls, full_loads, dt)
    series = out.pop("_series")
    out.update(
        scenario=sc.name,
        hub_motion=HUB_MOTION_NOTE,
        flight_status=summary.get("status"),
        flight_error=flight_error,
        trim_wall_s=t_trim,
        flight_wall_s=summary.get("wall_time_s"),
        full_replay_wall_s=t_full,
    )
    if plots is not None:
        try:
            _plot_time(Path(plots) / f"hub_loads_{name or sc.name}.png", series, out, sc.name)
        except Exception as e:  # noqa: BLE001
            out["plot_error"] = _err(e)
    return out


def full_in_loop(ctx: Context, scenario, duration: float | None = None) -> dict:
    """Diagnostic (module docstring, (c)): ``scenario`` flown closed loop with the FULL rotor; the RMS of
    the in-plane hub force X above 60 rad/s (the progressing lag mode, about 77 rad/s) in consecutive 4 s
    windows, and its growth rate [1/s] from the first to the last window."""
    from scipy.signal import butter, sosfiltfilt

    from sim.loop import Flight, FlightDiverged, make_rotor
    from sim.scenario import load_scenario

    sc = load_scenario(scenario)
    rec = RecordingRotor(make_rotor("full", ctx.aircraft))
    fl = Flight(sc, rotor="full", rotor_model=rec, duration=duration)
    rec.start()
    try:
        fl.run()
    except FlightDiverged:
        pass
    X = np.array(rec.returned)[:, 0]
    dt = rec.dts[0]
    hp = sosfiltfilt(butter(4, 60.0, "highpass", fs=2 * np.pi / dt, output="sos"), X)
    n = int(round(4.0 / dt))
    rms = [float(np.sqrt(np.mean(hp[k:k + n] ** 2))) for k in range(0, len(hp) - n + 1, n)]
    growth = math.log(rms[-1] / rms[0]) / (4.0 * (len(rms) - 1)) if len(rms) > 1 and rms[0] > 0 else None
    return {"scenario": sc.name, "x_above_60_rad_s_rms_per_4s_N": rms, "growth_rate_1_s": growth}


# ============================================================================ (e) whole vehicle
def _x0_of(tr) -> np.ndarray:
    """The trim unknowns (8,) of a VehicleTrim, to warm-start the next speed."""
    from sim.core import state as S

    if getattr(tr, "inceptors", None) is not None:  # an aircraft with several main rotors
        from sim.trim.aircraft import multi_trim_unknowns

        return multi_trim_unknowns(tr)
    return np.array([*tr.controls, tr.phi, tr.theta, tr.psi - tr.condition.heading, tr.state[S.I_LAM_TR]])


def trim_speeds(ctx: Context, quick: bool) -> tuple:
    """The speeds [kn] of part (e): the Bo-105's (:data:`TRIM_SPEEDS_KN`) for a single-rotor aircraft; for
    one with several main rotors hover to 90 % of the envelope's in-plane speed (level flight), 6 speeds
    (3 with ``quick``)."""
    if ctx.aircraft.n_rotors == 1:
        return TRIM_SPEEDS_QUICK_KN if quick else TRIM_SPEEDS_KN
    top = 0.9 * float(ctx.db.envelope[0, 1]) * ctx.omega_r / 0.514444
    return tuple(float(v) for v in np.round(np.linspace(0.0, top, 3 if quick else 6), 1))


def trim_comparison(ctx: Context, speeds_kn, altitude_m: float = 0.0) -> dict:
    """Part (e), trim: ``trim_vehicle`` with the ROM and with the full rotor at each speed; differences
    of controls and attitudes [deg] (see the module docstring)."""
    from sim.airframe import airframe_params, hub_motion
    from sim.core import state as S
    from sim.loop import make_rotor
    from sim.rotor.rom import flight_parameters
    from sim.trim import FlightCondition, trim_vehicle

    ac = ctx.aircraft
    ap = airframe_params(ac, altitude0=altitude_m)
    if ac.n_rotors > 1:  # every rotor of the aircraft, the ROM ones on this database
        from sim.vehicle import make_rotors

        rotors = {"full": make_rotors(ac, "full"), "rom": make_rotors(ac, "rom", database=ctx.path)}
        names = (*ac.mixing.pitches, "pitch", "roll")
    else:
        rotors = {"full": make_rotor("full", ac), "rom": ctx.rom()}
        names = ("theta0", "theta1s", "theta1c", "theta0_tail", "pitch", "roll")
    prev = {"full": None, "rom": None}
    rows = []
    for v in speeds_kn:
        cond = FlightCondition.from_user(speed_kn=float(v), altitude_m=altitude_m)
        row = {"speed_kn": float(v)}
        trims = {}
        for kind, rotor in rotors.items():
            t0 = time.perf_counter()
            tr, err = None, None
            for x0 in [prev[kind], None] if prev[kind] is not None else [None]:
                try:
                    tr = trim_vehicle(ac, rotor, cond, ap=ap, x0=x0)
                    break
                except Exception as e:  # noqa: BLE001 - TrimFailure or rotor trouble: recorded, next speed
                    err = _err(e)
            row[f"{kind}_wall_s"] = time.perf_counter() - t0
            if tr is None:
                row[f"{kind}_error"] = err
                continue
            prev[kind] = _x0_of(tr)
            trims[kind] = tr
            vals = [*np.degrees(tr.controls), math.degrees(tr.theta), math.degrees(tr.phi)]
            row[kind] = dict(zip(names, (float(x) for x in vals), strict=True))
            if kind == "rom":
                hub = (tr.rotor_hubs[0] if ac.n_rotors > 1 else hub_motion(ap, tr.state, np.zeros(S.N_STATE)))
                mu, mu_z, _ = flight_parameters(hub.vel, ac.main_rotor.omega, ac.main_rotor.radius)
                env = ctx.db.envelope
                row["rom_mu"], row["rom_mu_z"] = mu, mu_z
                row["in_envelope"] = bool(env[0, 0] <= mu <= env[0, 1] and env[1, 0] <= mu_z <= env[1, 1])
        if len(trims) == 2:
            d = {k: abs(row["rom"][k] - row["full"][k]) for k in names}
            row["abs_diff_deg"] = d
            row["max_abs_diff_deg"] = max(d.values())
        rows.append(row)
    diffs = [r["max_abs_diff_deg"] for r in rows if "max_abs_diff_deg" in r]
    inside = [r["max_abs_diff_deg"] for r in rows if "max_abs_diff_deg" in r and r.get("in_envelope")]
    return {
        "trim_rom_vs_full_max_deg": float(max(diffs)) if diffs else None,
        "max_deg_in_envelope": float(max(inside)) if inside else None,
        "n_speeds": len(rows),
        "n_compared": len(diffs),
        "n_failed": len(rows) - len(diffs),
        "altitude_m": altitude_m,
        "per_speed": rows,
    }


def manoeuvre_comparison(ctx: Context, scenario, duration: float | None = None, plots=None) -> dict:
    """Part (e), closed loop: fly ``scenario`` with each rotor; RMS differences of airspeed [kn],
    altitude [m] and attitudes [deg], and ``speed_full_over_rom`` from the loop wall times."""
    from sim.conventions import KT
    from sim.loop import Flight, FlightDiverged
    from sim.scenario import load_scenario

    sc = load_scenario(scenario)
    res, summ, errs = {}, {}, {}
    for kind in ("full", "rom"):
        if ctx.aircraft.n_rotors > 1:  # every main rotor, the ROM ones on this database
            from sim.vehicle import make_rotors

            model = make_rotors(ctx.aircraft, "rom", database=ctx.path) if kind == "rom" else None
        else:
            model = ctx.rom() if kind == "rom" else None
        fl = Flight(sc, rotor=kind, rotor_model=model, duration=duration, aircraft=ctx.aircraft.path)
        try:
            r = fl.run()
        except FlightDiverged as e:
            r, errs[kind] = e.result, str(e)
        res[kind], summ[kind] = r, r.summary
    n = min(res["full"].n_rows, res["rom"].n_rows)
    t = res["full"].channel("t")[:n]
    chans = {
        "airspeed_kn": ("airspeed", 1.0 / KT),
        "altitude_m": ("alt", 1.0),
        "roll_deg": ("phi", 180.0 / math.pi),
        "pitch_deg": ("theta", 180.0 / math.pi),
        "heading_deg": ("psi", 180.0 / math.pi),
    }
    rms, mx, series = {}, {}, {}
    for key, (ch, sc_) in chans.items():
        a = res["full"].channel(ch)[:n] * sc_
        b = res["rom"].channel(ch)[:n] * sc_
        d = b - a
        if key == "heading_deg":
            d = (d + 180.0) % 360.0 - 180.0
        rms[key] = float(np.sqrt(np.mean(d**2)))
        mx[key] = float(np.max(np.abs(d)))
        series[key] = (a, b)
    per_s = {k: summ[k]["wall_time_s"] / max(summ[k]["duration_s"], 1e-9) for k in summ}
    out = {
        "scenario": sc.name,
        "duration_s": float(t[-1]),
        "rms_diff": rms,
        "max_abs_diff": mx,
        "wall_per_sim_s": per_s,
        "speed_full_over_rom": float(per_s["full"] / per_s["rom"]) if per_s["rom"] > 0 else None,
        "status": {k: summ[k]["status"] for k in summ},
        "errors": errs,
        "rom_out_of_envelope_frac": float(np.mean(res["rom"].channel("out_of_envelope")[:n] > 0.5)),
    }
    if plots is not None:
        try:
            _plot_manoeuvre(Path(plots) / f"manoeuvre_{sc.name}.png", t, series, sc.name)
        except Exception as e:  # noqa: BLE001
            out["plot_error"] = _err(e)
    return out


# ============================================================================ acceptance
def _crit(name, doc, keys, threshold, op):
    """One acceptance entry: ``name`` says what is measured, ``keys`` where its value is in ``doc``."""
    value = _get(doc, *keys)
    ok = None
    if value is not None and isinstance(value, (int, float)) and math.isfinite(value):
        ok = (
            bool(value <= threshold)
            if op == "<="
            else bool(value >= threshold)
            if op == ">="
            else bool(value == threshold)
        )
    elif value is not None:
        ok = False
    return {
        "criterion": name,
        "value_key": ".".join(keys),
        "threshold": f"{op} {threshold:g}",
        "value": value,
        "pass": ok,
    }


def acceptance(doc: dict) -> list[dict]:
    """The acceptance criteria measured by validate-db, each saying what it measures (``criterion``),
    where its value is in the document (``value_key``), its threshold, the value and pass (None: not
    computed)."""
    heldout = (
        f"held-out transfer functions ({HELDOUT_SPEEDS_KN[0]:g} and {HELDOUT_SPEEDS_KN[1]:g} kn at shaft "
        f"{HELDOUT_SHAFT_DEG:g} deg, mid-cell points of the plan: conditions not in the database)"
    )
    training = "training transfer functions (the database's own conditions)"
    c = [
        _crit(f"{heldout}: mean CIFER cost J_ave", doc, ("heldout", "J_ave"), 100.0, "<="),
        _crit(
            f"{heldout}: no significant pair above CIFER cost J = {J_PAIR_LIMIT:g} (largest J_max)",
            doc,
            ("heldout", "J_max"),
            J_PAIR_LIMIT,
            "<=",
        ),
        _crit(
            f"{heldout}: no significant pair above J = {J_PAIR_LIMIT:g} with the CIFER cost as for measured "
            "data (each frequency point weighted by its linearity coherence between the two excitation "
            "amplitudes, only gamma^2 >= 0.8)",
            doc,
            ("heldout", "coherence_gated", "J_max"),
            J_PAIR_LIMIT,
            "<=",
        ),
        _crit(f"{heldout}: mean relative error", doc, ("heldout", "rel_err"), 0.10, "<="),
        _crit(f"{training}: mean CIFER cost J_ave", doc, ("training", "J_ave"), 50.0, "<="),
        _crit(
            "every identified pole stable on a 41 x 41 grid over the envelope (number of unstable poles)",
            doc,
            ("poles", "n_unstable"),
            0,
            "==",
        ),
        _crit(
            "pole loci smooth: largest jump between 41 x 41 neighbours refined 16-fold, its largest sub-step "
            "x 16 / the jump (1: locally linear, 16: a discontinuity)",
            doc,
            ("poles", "continuity_ratio"),
            4.0,
            "<=",
        ),
    ]
    for key, thr, label in (
        ("lateral_cyclic", 0.05, "40 kn level flight, 1 deg lateral cyclic at 1 rad/s (lateral_cyclic_40kn)"),
        ("decelerated_descent", 0.10, "decelerated descent from 80 to 25 kn (decelerated_descent)"),
    ):
        for ch, what in (("Z", "thrust"), ("L", "roll moment"), ("M", "pitch moment")):
            c.append(
                _crit(
                    f"{label}, its hub motion prescribed to both rotors: NRMSE of the low-passed {what} "
                    f"({ch}), ROM against the full model",
                    doc,
                    ("time_domain", key, "nrmse", ch),
                    thr,
                    "<=",
                )
            )
    c += [
        _crit(
            "vehicle trim with the ROM within 0.3 deg of the full model at every speed, sea level (largest "
            "difference of controls and attitudes) [deg]",
            doc,
            ("trim_rom_vs_full_max_deg",),
            0.3,
            "<=",
        ),
        _crit(
            f"vehicle trim with the ROM within 0.3 deg of the full model at {TRIM_ALTITUDE_M:.0f} m (ISA), "
            "at every speed where both rotors trim [deg]",
            doc,
            ("trim_rom_vs_full_max_deg_altitude",),
            0.3,
            "<=",
        ),
        _crit(
            "every trim speed trimmed with both rotors at sea level (number of speeds where one failed)",
            doc,
            ("trim", "n_failed"),
            0,
            "==",
        ),
        _crit(
            "a whole flight (accel_decel, pilot model on) at least 100x faster per simulated second with the "
            "ROM than with the full model",
            doc,
            ("speed_full_over_rom",),
            100.0,
            ">=",
        ),
    ]
    return c


def _get(doc, *keys):
    for k in keys:
        if not isinstance(doc, dict) or k not in doc:
            return None
        doc = doc[k]
    return doc


# ============================================================================ the whole validation
def validate(
    db_path=DEFAULT_DATABASE,
    out=None,
    plots=None,
    quick: bool = False,
    parts="a,b,c,d,e",
    build_cache=None,
    cache=None,
    durations: dict | None = None,
    trim_speeds_kn=None,
    manoeuvre=None,
    n_mid: int | None = None,
    max_train_compute: int | None = None,
    pole_grid: int = 41,
) -> dict:
    """Run the validation parts on ``db_path``; returns the JSON document (also written to ``out``,
    default ``<db>.validation.json``). ``durations``: {"lateral_cyclic", "decelerated_descent",
    "manoeuvre"} flight lengths [s] (None = the scenario's; ``quick`` shortens them); ``trim_speeds_kn``,
    ``manoeuvre`` (scenario path), ``n_mid``, ``max_train_compute``, ``pole_grid`` override the defaults
    (for tests). Raises ValueError/FileNotFoundError for a bad database (see :func:`open_database`)."""
    from rotor_db.atomic import atomic_write_text

    t_all = time.perf_counter()
    ctx = open_database(db_path, build_cache, cache)
    parts = {p.strip() for p in str(parts).split(",") if p.strip()}
    bad = parts - set("abcde")
    if bad:
        raise ValueError(f"--parts: unknown part(s) {sorted(bad)} (use a, b, c, d, e)")
    if plots is not None:
        Path(plots).mkdir(parents=True, exist_ok=True)
    dur = {"lateral_cyclic": 12.0, "decelerated_descent": 20.0, "manoeuvre": 30.0} if quick else {}
    dur.update(durations or {})
    prov = ctx.db.provenance
    doc = {
        "database": {
            "path": str(ctx.path),
            "content_sha256": ctx.content_sha256,
            "model_version": prov.get("model_version"),
            "job_code_version": prov.get("job_code_version"),
            "code_version": prov.get("code_version"),
            "aircraft": (prov.get("aircraft") or {}).get("name"),
            "build_config": (prov.get("build_config") or {}).get("file"),
            "envelope": {"mu": ctx.db.envelope[0].tolist(), "mu_z": ctx.db.envelope[1].tolist()},
            "n_states": int(ctx.db.structure.n_states),
        },
        "settings": {
            "quick": bool(quick),
            "parts": sorted(parts),
            "durations_s": dur,
            "build_cache": str(ctx.build_cache),
            "cache": str(ctx.cache),
        },
        "training": None,
        "heldout": None,
        "poles": None,
        "time_domain": {"lateral_cyclic": None, "decelerated_descent": None},
        "trim_rom_vs_full_max_deg": None,
        "trim": None,
        "manoeuvre": None,
        "speed_full_over_rom": None,
        "errors": {},
        "timing_s": {},
    }
    errors, timing = doc["errors"], doc["timing_s"]

    def part(name, fn):
        t0 = time.perf_counter()
        try:
            return fn()
        except Exception as e:  # noqa: BLE001 - a failing part must not lose the others
            errors[name] = _err(e)
            log.error("validate-db: part %s failed: %s", name, errors[name]["message"])
            return None
        finally:
            timing[name] = time.perf_counter() - t0

    if "a" in parts:
        r = part(
            "transfer_functions",
            lambda: frequency_domain(
                ctx, quick, n_mid=n_mid, max_train_compute=max_train_compute, plots=plots
            ),
        )
        if r is not None:
            doc["training"], doc["heldout"] = r.get("training"), r.get("heldout")
            errors.update({f"transfer_functions_{k}": v for k, v in r.get("errors", {}).items()})
    if "b" in parts:
        doc["poles"] = part("poles", lambda: pole_loci(ctx.db, pole_grid, plots))
    if "c" in parts:
        doc["time_domain"]["lateral_cyclic"] = part(
            "lateral_cyclic",
            lambda: time_domain(
                ctx,
                SCENARIOS / "lateral_cyclic_40kn.toml",
                dur.get("lateral_cyclic"),
                plots,
                "lateral_cyclic",
            ),
        )
        if not quick:
            doc["time_domain"]["full_in_loop"] = part(
                "full_in_loop", lambda: full_in_loop(ctx, SCENARIOS / "lateral_cyclic_40kn.toml"))
    if "d" in parts:
        doc["time_domain"]["decelerated_descent"] = part(
            "decelerated_descent",
            lambda: time_domain(
                ctx,
                SCENARIOS / "decelerated_descent.toml",
                dur.get("decelerated_descent"),
                plots,
                "decelerated_descent",
            ),
        )
    if "e" in parts:
        speeds = trim_speeds_kn if trim_speeds_kn is not None else trim_speeds(ctx, quick)
        tr = part("trim", lambda: trim_comparison(ctx, speeds))
        if tr is not None:
            doc["trim"] = tr
            doc["trim_rom_vs_full_max_deg"] = tr["trim_rom_vs_full_max_deg"]
        tra = part("trim_altitude", lambda: trim_comparison(ctx, speeds, altitude_m=TRIM_ALTITUDE_M))
        if tra is not None:
            doc["trim_altitude"] = tra
            doc["trim_rom_vs_full_max_deg_altitude"] = tra["trim_rom_vs_full_max_deg"]
        mn = part(
            "manoeuvre",
            lambda: manoeuvre_comparison(
                ctx, manoeuvre or SCENARIOS / "accel_decel.toml", dur.get("manoeuvre"), plots
            ),
        )
        if mn is not None:
            doc["manoeuvre"] = mn
            doc["speed_full_over_rom"] = mn["speed_full_over_rom"]
    doc["acceptance"] = acceptance(doc)
    doc["acceptance_summary"] = {
        "passed": sum(1 for c in doc["acceptance"] if c["pass"] is True),
        "failed": sum(1 for c in doc["acceptance"] if c["pass"] is False),
        "not_computed": sum(1 for c in doc["acceptance"] if c["pass"] is None),
    }
    timing["total"] = time.perf_counter() - t_all
    out = Path(out) if out is not None else ctx.path.with_name(ctx.path.name + ".validation.json")
    text = json.dumps(_jsonable(doc), indent=1)
    atomic_write_text(out, text)
    doc["_out"] = str(out)
    return doc


def _err(e: BaseException) -> dict:
    tb = traceback.extract_tb(e.__traceback__)
    where = f"{Path(tb[-1].filename).name}:{tb[-1].lineno}" if tb else ""
    return {"type": type(e).__name__, "message": str(e), "where": where}


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items() if not str(k).startswith("_")}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ============================================================================ plots
def _fig():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> None:
    from rotor_db.atomic import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=80))


def _plot_tf(path: Path, db, data, name: str) -> None:
    plt = _fig()
    from matplotlib.ticker import NullFormatter

    pts, om, H, labels = data
    conds = (
        list(range(len(pts)))
        if len(pts) <= 4
        else sorted({0, len(pts) // 3, 2 * len(pts) // 3, len(pts) - 1})
    )
    fig, axes = plt.subplots(2, len(MAIN_PAIRS), figsize=(3.6 * len(MAIN_PAIRS), 6.5), squeeze=False)
    wd = np.geomspace(om.min(), om.max(), 200)
    for c, (o, j, lab) in enumerate(MAIN_PAIRS):
        for n, ll in enumerate(conds):
            col = f"C{n}"
            Hd = db.frequency_response(pts[ll : ll + 1], wd)[0, o, j]
            axes[0, c].semilogx(wd, 20 * np.log10(np.abs(Hd) + 1e-300), col, label=labels[ll])
            axes[0, c].semilogx(om[j], 20 * np.log10(np.abs(H[ll, o, j]) + 1e-300), col + "o", ms=4)
            axes[1, c].semilogx(wd, np.degrees(np.angle(Hd)), col)
            axes[1, c].semilogx(om[j], np.degrees(np.angle(H[ll, o, j])), col + "o", ms=4)
        axes[0, c].set_title(lab, fontsize=9)
        for a in axes[:, c]:
            a.xaxis.set_minor_formatter(NullFormatter())
        axes[1, c].set_xlabel("omega [rad/s]")
    axes[0, 0].set_ylabel("|H| [dB, SI]")
    axes[1, 0].set_ylabel("phase [deg]")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"{name}: identified (line) vs sampled full model (o)")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _plot_poles(path: Path, mus, mzs, P) -> None:
    plt = _fig()
    n = len(mus)
    sel = sorted({0, n // 2, n - 1})
    fig, ax = plt.subplots(2, 2, figsize=(11, 8))
    for s, j in enumerate(sel):
        for k in range(P.shape[2]):
            lab = f"mu_z {mzs[j]:.3f}" if k == 0 else None
            ax[0, 0].plot(mus, P[:, j, k].real, color=f"C{s}", lw=0.9, label=lab)
            ax[1, 0].plot(mus, P[:, j, k].imag, color=f"C{s}", lw=0.9)
            lab = f"mu {mus[j]:.3f}" if k == 0 else None
            ax[0, 1].plot(mzs, P[j, :, k].real, color=f"C{s}", lw=0.9, label=lab)
            ax[1, 1].plot(mzs, P[j, :, k].imag, color=f"C{s}", lw=0.9)
    ax[0, 0].set_ylabel("Re [1/s]")
    ax[1, 0].set_ylabel("Im [rad/s]")
    ax[1, 0].set_xlabel("mu")
    ax[1, 1].set_xlabel("mu_z")
    ax[0, 0].set_title("poles vs mu")
    ax[0, 1].set_title("poles vs mu_z")
    ax[0, 0].legend(fontsize=7)
    ax[0, 1].legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _plot_time(path: Path, series, res: dict, name: str) -> None:
    plt = _fig()
    t, full, full_lp, rom, rom_lp = series
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    units = ("N", "N", "N", "N m", "N m", "N m")
    for i, ch in enumerate(HUB_CHANNELS):
        a = axes[i % 3, i // 3]
        a.plot(t, full[:, i], color="0.8", lw=0.5, label="full (raw)")
        a.plot(t, full_lp[:, i], "C0", lw=1.0, label="full (low-passed)")
        a.plot(t, rom_lp[:, i], "C3--", lw=1.0, label="ROM (low-passed)")
        a.set_ylabel(f"{ch} [{units[i]}]")
        a.set_title(f"{ch}: NRMSE {res['nrmse'][ch]:.3f}", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    axes[2, 0].set_xlabel("t [s]")
    axes[2, 1].set_xlabel("t [s]")
    fig.suptitle(
        f"{name}: hub loads, ROM replay vs full rotor (cutoff {res['lowpass']['cutoff_rad_s']:.1f} rad/s)"
    )
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def _plot_manoeuvre(path: Path, t, series, name: str) -> None:
    plt = _fig()
    fig, axes = plt.subplots(len(series), 1, figsize=(9, 2.0 * len(series)), sharex=True)
    for a, (key, (f, r)) in zip(axes, series.items(), strict=True):
        a.plot(t, f, "C0", label="full rotor")
        a.plot(t, r, "C3--", label="ROM")
        a.set_ylabel(key)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{name}: flown with each rotor")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


# ============================================================================ CLI
def _text_report(doc: dict) -> str:
    lines = [
        f"validate-db {doc['database']['path']} (sha256 {str(doc['database']['content_sha256'])[:16]}...)"
    ]
    for k in ("training", "heldout"):
        m = doc.get(k)
        if m:
            lines.append(
                f"  {k:9s} J_ave {m['J_ave']:8.1f}  J_max {m['J_max']:8.1f}  rel_err {m['rel_err']:.3f} "
                f"({m['n_conditions']} conditions, {m['n_pairs']} significant pairs, "
                f"{m.get('n_pairs_above', '?')} above J = {J_PAIR_LIMIT:g})"
            )
            cg = m.get("coherence_gated")
            if cg:
                lines.append(
                    f"  {'':9s} coherence-weighted, gamma^2 >= {cg['gamma2_min']:g}: "
                    f"J_ave {cg['J_ave']:8.1f}  J_max {cg['J_max']:8.1f}  "
                    f"({100 * cg['points_used_fraction']:.1f} % of the points)"
                )
    p = doc.get("poles")
    if p:
        lines.append(
            f"  poles     {p['grid'][0]}x{p['grid'][1]}: n_unstable {p['n_unstable']}, max Re "
            f"{p['max_real']:.3f} 1/s, max jump/range {p['max_jump_rel']:.3f}"
        )
        ts = p.get("term_sizes")
        if ts:
            lines.append(
                f"  {'':9s} largest single pole term / pair RMS: max {ts['max_over_rms']:.1f} "
                f"({ts['worst']['output']}/{ts['worst']['input']}), median {ts['median_over_rms']:.2f}, "
                f"{ts['n_pairs_above']} pairs above {ts['flag']:g}"
            )
    for k, v in (doc.get("time_domain") or {}).items():
        if v and "nrmse" in v:  # the full-rotor-in-the-loop growth measure has no NRMSE
            lines.append(f"  {k}: NRMSE " + ", ".join(f"{c} {v['nrmse'][c]:.3f}" for c in HUB_CHANNELS))
    if doc.get("trim_rom_vs_full_max_deg") is not None:
        lines.append(f"  trim ROM vs full: max {doc['trim_rom_vs_full_max_deg']:.3f} deg")
    if doc.get("trim_rom_vs_full_max_deg_altitude") is not None:
        lines.append(f"  trim ROM vs full at {TRIM_ALTITUDE_M:.0f} m: max "
                     f"{doc['trim_rom_vs_full_max_deg_altitude']:.3f} deg")
    if doc.get("speed_full_over_rom") is not None:
        lines.append(f"  speed full / ROM per simulated second: {doc['speed_full_over_rom']:.1f}")
    for c in doc.get("acceptance", []):
        mark = {True: "PASS", False: "FAIL", None: "n/a "}[c["pass"]]
        v = c["value"]
        vs = f"{v:.4g}" if isinstance(v, float) else str(v)
        lines.append(f"  [{mark}] {c['criterion']}: {vs} ({c['threshold']})")
    for k, e in (doc.get("errors") or {}).items():
        lines.append(f"  error in {k}: {e['type']}: {e['message']}")
    lines.append(f"  written to {doc.get('_out')}")
    return "\n".join(lines)


def run(args) -> int:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    for name in ("distributed", "dask", "numba"):
        logging.getLogger(name).setLevel(logging.WARNING)
    try:
        db, parts, manoeuvre = args.db, args.parts, None
        if args.aircraft is not None:
            from sim.config.aircraft import aircraft_path, load_aircraft

            ac = load_aircraft(args.aircraft)
            if ac.n_rotors > 1:
                db = db or ac.rotors[0].placement.database
                if parts == "a,b,c,d,e":
                    parts = "a,b,e"
                manoeuvre = SCENARIOS / f"{aircraft_path(args.aircraft).stem}_doublets.toml"
        doc = validate(
            db or str(DEFAULT_DATABASE),
            out=args.out,
            plots=args.plots,
            quick=args.quick,
            parts=parts,
            build_cache=args.build_cache,
            cache=args.cache,
            manoeuvre=manoeuvre,
        )
    except (FileNotFoundError, ValueError) as e:  # bad database or arguments: clear message, exit 2
        print(f"helisim validate-db: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(_jsonable(doc), indent=1))
    else:
        print(_text_report(doc))
    return 0


if __name__ == "__main__":  # pragma: no cover
    import argparse

    p = argparse.ArgumentParser(prog="validate_db")
    add_arguments(p)
    sys.exit(run(p.parse_args()))

"""``helisim design-study [CONFIG.toml]``: response-surface blade design for low vibration with the full
rotor (the method of Ganguli et al.'s response-surface study of the uniform Bo-105 blade).

Design variables: multiplicative factors on the baseline blade (``[variables]`` of the config, any subset
of mass per length, flap, lag and torsion stiffness; ``tools.vibration_sweep.scaled_aircraft``), in coded
units per stage: ``factor_i = centre_i + x_i range_i`` (x = +-1 at the stage's +-range).

Each stage:

1. a central composite design (:func:`central_composite`: the 2^k factorial, 2k axial points at
   alpha = sqrt(k) and the centre); every point a full-model trimmed periodic solution at the config's
   advance ratio, C_T/sigma and shaft angle (``tools.vibration_sweep.run_case``), fanned out on Dask and
   cached like the database jobs (``tools/jobcache.py``: resumable); a point whose trim fails is reported
   and left out of the fit;
2. full second-order response surfaces of J, J_1p and J_2p (``sim.vibration``) by ordinary least squares
   (statsmodels OLS: coefficients, R^2, adjusted R^2, residuals);
3. minimisation of F(x) = J_rs(x)/J_0 + w (max(0, g1)^2 + max(0, g2)^2 + max(0, g3)^2), quadratic
   exterior penalties of weight w = ``[optimizer] penalty`` (100, the study's choice), with
   g1 = J_1p,rs/J_1p,0 - 1, g2 = J_2p,rs/J_2p,0 - 1 (the baseline's fatigue measures, full model) and the
   trust region g3 = sum x_i^2 / k - 1 (sum x_i^2 <= k), by a genetic algorithm (pymoo GA) over
   |x_i| <= sqrt(k); beside it the same GA with the constraints handled as constraints (feasibility
   first), reported for comparison;
4. the optimum verified with the full model (the response surface's prediction against the truth).

The next stage is centred on the best verified feasible design so far with the ranges times
``[study] range_shrink``; the study stops after ``max_stages`` or when a stage improves the best verified
J by less than ``stall_pct`` percent of the baseline's. The rotating blade frequencies
(``helisim modes``) are reported at the baseline and the optimum. Outputs in ``--out DIR``:
``design_study.json``, ``response_surface.png`` (two variables with the constraint boundaries and the
optimum), ``hub_loads.png`` (N_b/rev hub loads at baseline and optimum), ``residuals.png``.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from sim.config.toml_tables import ConfigError, Table, read_toml

__all__ = [
    "add_arguments",
    "run",
    "load_study",
    "central_composite",
    "quadratic_terms",
    "fit_surface",
    "optimise",
    "study",
    "DEFAULT_CONFIG",
    "StudyConfigError",
]

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = ROOT / "scenarios" / "design" / "bo105_vibration.toml"

_STUDY_DEFAULTS = {
    "name": "design study",
    "aircraft": "",
    "mu": 0.3,
    "ct_sigma": 0.07,
    "shaft_angle_deg": -6.0,
    "max_stages": 4,
    "stall_pct": 1.0,
    "range_shrink": 0.5,
}
_OPTIMIZER_DEFAULTS = {"penalty": 100.0, "population": 60, "generations": 80, "seed": 1}


class StudyConfigError(ConfigError):
    """A design-study config that cannot be used (the message names file, key and value)."""


def load_study(path=None) -> dict:
    """Read and check a design-study config (module docstring; the shipped default when ``path`` is None)
    with the one TOML helper (:mod:`sim.config.toml_tables`: every table's keys first, an unknown one named
    with the closest valid key, then the values). Raises :class:`StudyConfigError` naming the file, the
    key path and the value."""
    from sim.rotor.aeroelastic.params import ModelOptions
    from tools.vibration_sweep import DESIGN_VARIABLES

    p = Path(path) if path else DEFAULT_CONFIG
    top = Table(read_toml(p, "design-study config", StudyConfigError, StudyConfigError), p,
                error=StudyConfigError)
    top.check_keys(("study", "variables", "optimizer", "model"))
    st, var, opt, mod = (top.table(t) or Table({}, p, t, StudyConfigError)
                         for t in ("study", "variables", "optimizer", "model"))
    st.check_keys(_STUDY_DEFAULTS)
    var.check_keys(DESIGN_VARIABLES)
    opt.check_keys(_OPTIMIZER_DEFAULTS)
    mod.check_keys(ModelOptions._fields)

    d = _STUDY_DEFAULTS
    study = {
        "name": st.string("name", d["name"]),
        "aircraft": st.string("aircraft", d["aircraft"]),
        "mu": st.number("mu", "", d["mu"], ge=0.0, lt=0.5),
        "ct_sigma": st.number("ct_sigma", "", d["ct_sigma"], gt=0.0, lt=0.3),
        # kept in degrees, as given (the job specs carry it so)
        "shaft_angle_deg": st.number("shaft_angle_deg", "", d["shaft_angle_deg"]),
        "max_stages": st.number("max_stages", "", d["max_stages"], ge=1, integer=True),
        "stall_pct": st.number("stall_pct", "", d["stall_pct"], ge=0.0),
        "range_shrink": st.number("range_shrink", "", d["range_shrink"], gt=0.0, le=1.0),
    }
    d = _OPTIMIZER_DEFAULTS
    optimizer = {
        "penalty": opt.number("penalty", "", d["penalty"], gt=0.0),
        "population": opt.number("population", "", d["population"], ge=4, integer=True),
        "generations": opt.number("generations", "", d["generations"], ge=1, integer=True),
        "seed": opt.number("seed", "", d["seed"], integer=True),
    }
    given = [k for k in DESIGN_VARIABLES if k in var.t]
    if not given:
        raise StudyConfigError(
            f"{p}: variables: [variables] is empty: name at least one design variable of "
            f"{', '.join(DESIGN_VARIABLES)} with its stage-1 range (a fraction, e.g. flap = 0.25)"
        )
    variables = {}
    for k in given:
        v = var.number(k, "", gt=0.0)  # the range: a fraction of the baseline, e.g. 0.25 for +-25%
        axial = v * math.sqrt(len(given))
        if axial >= 1.0:
            raise var.error(k, f"range {v!r}: the axial points (sqrt(k) ranges = {axial:.3g}) would reach "
                               "a zero or negative factor")
        variables[k] = v
    model = _model_options(mod, ModelOptions())
    for t in (st, var, opt, mod, top):
        t.finish()
    return {"path": str(p), "study": study, "variables": variables, "optimizer": optimizer, "model": model}


def _model_options(tab: Table, defaults) -> dict:
    """The full-model options of ``[model]`` (``ModelOptions`` fields, each of its default's type),
    checked by the rotor's own option check."""
    from sim.rotor.aeroelastic.params import check_options

    out = {}
    for k in tab.t:
        d = getattr(defaults, k)
        if isinstance(d, str):
            out[k] = tab.string(k)
        elif isinstance(d, int):
            out[k] = tab.number(k, "", integer=True)
        else:
            out[k] = tab.number(k, "")
    try:
        check_options(defaults._replace(**out))
    except ValueError as e:
        raise tab.error_class(f"{tab.path}: model: {e}") from None
    return out


# ============================================================================ design and surfaces
def central_composite(k: int) -> np.ndarray:
    """Coded points (n, k) of the central composite design: the 2^k factorial (+-1), 2k axial points at
    +-sqrt(k) (spherical: every non-centre point on or inside the sphere of radius sqrt(k)) and one
    centre point."""
    if k < 1:
        raise ValueError("central composite design: need k >= 1 variables")
    fact = np.array(list(itertools.product((-1.0, 1.0), repeat=k)))
    a = math.sqrt(k)
    axial = np.vstack([s * a * np.eye(k)[i] for i in range(k) for s in (-1.0, 1.0)])
    return np.vstack((fact, axial, np.zeros((1, k))))


def quadratic_terms(x: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """The full second-order model's regressors of coded points x (n, k): 1, x_i, x_i x_j (i < j), x_i^2;
    and their names."""
    x = np.atleast_2d(x)
    n, k = x.shape
    cols, names = [np.ones(n)], ["1"]
    for i in range(k):
        cols.append(x[:, i])
        names.append(f"x{i + 1}")
    for i in range(k):
        for j in range(i + 1, k):
            cols.append(x[:, i] * x[:, j])
            names.append(f"x{i + 1}*x{j + 1}")
    for i in range(k):
        cols.append(x[:, i] ** 2)
        names.append(f"x{i + 1}^2")
    return np.column_stack(cols), names


def fit_surface(x: np.ndarray, y: np.ndarray) -> dict:
    """Least-squares full quadratic response surface of y over coded x (statsmodels OLS): coefficients
    (by name), R^2, adjusted R^2, residuals, fitted values, and the coefficient vector for prediction."""
    import statsmodels.api as sm

    X, names = quadratic_terms(x)
    if X.shape[0] < X.shape[1]:
        raise ValueError(f"response surface: {X.shape[0]} points for {X.shape[1]} coefficients")
    res = sm.OLS(np.asarray(y, float), X).fit()
    dof = X.shape[0] - X.shape[1]
    return {
        "coefficients": {n: float(c) for n, c in zip(names, res.params, strict=True)},
        "r2": float(res.rsquared),
        "r2_adj": float(res.rsquared_adj) if dof > 0 else None,
        "residuals": [float(v) for v in res.resid],
        "fitted": [float(v) for v in res.fittedvalues],
        "std_errors": [float(v) for v in res.bse] if dof > 0 else None,
        "beta": [float(v) for v in res.params],
    }


def trimmed(results: list[dict]) -> list[int]:
    """Indices of the design points whose full-model trim succeeded (the others are reported in the
    stage's ``points`` with their message and left out of the fit)."""
    return [
        i for i, r in enumerate(results) if r.get("status") == "ok" and math.isfinite(r.get("J", math.nan))
    ]


def predict(surface: dict, x) -> np.ndarray:
    X, _ = quadratic_terms(np.atleast_2d(x))
    return X @ np.asarray(surface["beta"])


def optimise(
    rs: dict,
    base: dict,
    k: int,
    penalty: float,
    population: int,
    generations: int,
    seed: int,
    margins=(0.0, 0.0),
):
    """Minimise the response surface of J under the fatigue and trust-region constraints (module
    docstring) with pymoo's GA: exterior penalties and constraint handling. ``margins`` tighten the two
    fatigue constraints of the constraint-handling GA (g_i + margin_i <= 0: the back-off after a
    verification found the response surface optimistic). Returns two dicts ``{"coded", "F", "J_rs",
    "J_1p_rs", "J_2p_rs", "g"}`` (penalised, constrained)."""
    from pymoo.algorithms.soo.nonconvex.ga import GA
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    a = math.sqrt(k)

    def parts(x):
        j = predict(rs["J"], x)
        g = np.column_stack(
            (
                predict(rs["J_1p"], x) / base["J_1p"] - 1.0,
                predict(rs["J_2p"], x) / base["J_2p"] - 1.0,
                np.sum(x * x, axis=1) / k - 1.0,
            )
        )
        return j, g

    class Penalised(Problem):
        def __init__(self):
            super().__init__(n_var=k, n_obj=1, xl=-a, xu=a)

        def _evaluate(self, x, out, *args, **kwargs):
            j, g = parts(x)
            out["F"] = j / base["J"] + penalty * np.sum(np.maximum(g, 0.0) ** 2, axis=1)

    class Constrained(Problem):
        def __init__(self):
            super().__init__(n_var=k, n_obj=1, n_ieq_constr=3, xl=-a, xu=a)

        def _evaluate(self, x, out, *args, **kwargs):
            j, g = parts(x)
            out["F"] = j / base["J"]
            out["G"] = g + np.array([margins[0], margins[1], 0.0])

    results = []
    for prob in (Penalised(), Constrained()):
        r = minimize(
            prob,
            GA(pop_size=population, eliminate_duplicates=True),
            ("n_gen", generations),
            seed=seed,
            verbose=False,
        )
        x = np.atleast_2d(r.X if r.X is not None else np.zeros(k))
        j, g = parts(x)
        results.append(
            {
                "coded": [float(v) for v in x[0]],
                "F": float(np.atleast_1d(r.F)[0]) if r.F is not None else None,
                "J_rs": float(j[0]),
                "J_1p_rs": float(predict(rs["J_1p"], x)[0]),
                "J_2p_rs": float(predict(rs["J_2p"], x)[0]),
                "g": [float(v) for v in g[0]],
            }
        )
    return results[0], results[1]


# ============================================================================ the study
def _frequencies(aircraft, factors) -> list:
    from sim.config.aircraft import load_aircraft
    from sim.rotor.blade_modes import modes_summary
    from tools.vibration_sweep import scaled_aircraft

    m = modes_summary(scaled_aircraft(load_aircraft(aircraft or None), factors))
    return [{"kind": x["kind"], "index": x["index"], "per_rev": x["freq_per_rev"]} for x in m["modes"]]


def study(cfg: dict, cache_dir, workers: int = 2, scheduler=None, progress: bool = True, log=print) -> dict:
    """Run the design study of a loaded config (:func:`load_study`); returns the JSON document."""
    from sim.config.aircraft import load_aircraft
    from sim.vibration import reference_mass_per_length
    from tools.jobcache import JobCache, aircraft_hash, cached_stage, job_key, model_version
    from tools.vibration_sweep import code_version, run_case

    t0 = time.perf_counter()
    s, o = cfg["study"], cfg["optimizer"]
    ac = load_aircraft(s["aircraft"] or None)
    path = str(ac.path)
    names = list(cfg["variables"])
    k = len(names)
    omega_r = ac.main_rotor.omega * ac.main_rotor.radius
    speed_kn = s["mu"] * omega_r / 0.514444
    m0 = reference_mass_per_length(ac)
    ah, mv, cv = aircraft_hash(ac), model_version(), code_version()
    cache = JobCache(cache_dir)
    jobs = {"cached": 0, "computed": 0}

    def spec(factors):
        return {
            "kind": "vibration case",
            "aircraft": path,
            "speed_kn": float(speed_kn),
            "model": dict(cfg["model"]),
            "m0": m0,
            "blade_factors": {n: float(factors[n]) for n in names},
            "ct_sigma": float(s["ct_sigma"]),
            "shaft_angle_deg": float(s["shaft_angle_deg"]),
        }

    def evaluate(designs: list[dict], what: str) -> list[dict]:
        specs = {i: spec(d) for i, d in enumerate(designs)}
        keys = {i: job_key(sp, ah, mv, cv) for i, sp in specs.items()}
        # a verification (one or two points) runs in this process, warm: no cluster start for it
        small = len(designs) <= 2 and scheduler is None
        done, nc, ncomp = cached_stage(
            run_case, specs, keys, cache, what, 0 if small else workers, scheduler, progress,
            first_in_driver=True,
        )
        jobs["cached"] += nc
        jobs["computed"] += ncomp
        return [done[i] for i in range(len(designs))]

    one = {n: 1.0 for n in names}
    b = evaluate([one], "design study: baseline")[0]
    if b["status"] != "ok":
        raise ValueError(f"{cfg['path']}: the baseline design does not trim: {b['message']}")
    base = {"J": b["J"], "J_1p": b["root_1p"], "J_2p": b["root_2p"]}
    log(f"baseline: J = {base['J']:.6g}, J_1p = {base['J_1p']:.6g}, J_2p = {base['J_2p']:.6g}")
    doc = {
        "what": "response-surface blade design study (helisim design-study)",
        "config": cfg["path"],
        "name": s["name"],
        "aircraft": ac.name,
        "variables": names,
        "condition": {
            "mu": s["mu"],
            "speed_kn": speed_kn,
            "ct_sigma": s["ct_sigma"],
            "shaft_angle_deg": s["shaft_angle_deg"],
            "model": cfg["model"],
        },
        "objective": "J = |F_4p| + |M_4p| (sim.vibration); constraints J_1p <= J_1p,0, J_2p <= J_2p,0, "
        "sum x^2 <= k; F = J/J_0 + penalty * sum max(0, g)^2",
        "penalty": o["penalty"],
        "baseline": {
            "J": base["J"],
            "J_1p": base["J_1p"],
            "J_2p": base["J_2p"],
            "design": one,
            "hub_nbrev": b["hub_nbrev"],
            "frequencies_per_rev": _frequencies(s["aircraft"], one),
        },
        "stages": [],
        "model_version": mv,
    }
    centre = dict(one)
    ranges = dict(cfg["variables"])
    best = {
        "J": base["J"],
        "design": dict(one),
        "J_1p": base["J_1p"],
        "J_2p": base["J_2p"],
        "stage": 0,
        "hub_nbrev": b["hub_nbrev"],
    }
    xs = central_composite(k)
    for st in range(1, s["max_stages"] + 1):
        designs = [{n: centre[n] + x[i] * ranges[n] for i, n in enumerate(names)} for x in xs]
        res = evaluate(designs, f"design study: stage {st} ({len(designs)} points)")
        ok = trimmed(res)
        points = [
            {
                "coded": [float(v) for v in xs[i]],
                "design": designs[i],
                "status": res[i]["status"],
                "message": res[i]["message"],
                **(
                    {"J": res[i]["J"], "J_1p": res[i]["root_1p"], "J_2p": res[i]["root_2p"]}
                    if i in ok
                    else {}
                ),
            }
            for i in range(len(designs))
        ]
        n_terms = quadratic_terms(np.zeros((1, k)))[0].shape[1]
        if len(ok) < n_terms:
            log(f"stage {st}: only {len(ok)} of {len(designs)} points trimmed, {n_terms} needed: stop")
            doc["stages"].append(
                {
                    "stage": st,
                    "ranges": dict(ranges),
                    "centre": dict(centre),
                    "points": points,
                    "rs": None,
                    "optimum": None,
                    "stopped": "too few trimmed points",
                }
            )
            break
        X = xs[ok]
        rs = {
            key: fit_surface(X, [res[i][src] for i in ok])
            for key, src in (("J", "J"), ("J_1p", "root_1p"), ("J_2p", "root_2p"))
        }
        cands = []
        margins = (0.0, 0.0)
        for attempt in range(3):
            pen, con = optimise(
                rs, base, k, o["penalty"], o["population"], o["generations"], o["seed"] + st, margins
            )
            todo = (
                [("penalty GA", pen), ("constrained GA", con)] if attempt == 0 else [("constrained GA", con)]
            )
            ds = [
                {n: centre[n] + np.array(r["coded"])[i] * ranges[n] for i, n in enumerate(names)}
                for _, r in todo
            ]
            vs = evaluate(ds, f"design study: stage {st} verification {attempt + 1}")
            for (method, r), d, v in zip(todo, ds, vs, strict=True):
                c = {
                    "method": method,
                    "margins": list(margins),
                    "coded": r["coded"],
                    "design": d,
                    "J_rs": r["J_rs"],
                    "J_1p_rs": r["J_1p_rs"],
                    "J_2p_rs": r["J_2p_rs"],
                    "F": r["F"],
                    "g_rs": r["g"],
                    "status": v["status"],
                    "message": v["message"],
                }
                if v["status"] == "ok":
                    c.update(
                        J_full=v["J"],
                        J_1p=v["root_1p"],
                        J_2p=v["root_2p"],
                        constraints_ok=bool(v["root_1p"] <= base["J_1p"] and v["root_2p"] <= base["J_2p"]),
                        rs_error_pct=100.0 * (r["J_rs"] - v["J"]) / v["J"],
                        hub_nbrev=v["hub_nbrev"],
                    )
                else:
                    c.update(J_full=None, J_1p=None, J_2p=None, constraints_ok=False)
                cands.append(c)
            feasible = [c for c in cands if c["constraints_ok"]]
            if feasible:
                break
            last = cands[-1]
            if last["J_full"] is None:
                break
            # back-off: tighten each fatigue constraint by the violation the full model showed (+0.1 %)
            margins = (
                margins[0] + max(last["J_1p"] / base["J_1p"] - 1.0, 0.0) + 1e-3,
                margins[1] + max(last["J_2p"] / base["J_2p"] - 1.0, 0.0) + 1e-3,
            )
        feasible = [c for c in cands if c["constraints_ok"]]
        opt = dict(min(feasible, key=lambda c: c["J_full"]) if feasible else cands[0])
        opt["candidates"] = cands
        d_opt = opt["design"]
        v = {
            "J": opt["J_full"],
            "root_1p": opt["J_1p"],
            "root_2p": opt["J_2p"],
            "hub_nbrev": opt.get("hub_nbrev"),
        }
        stage = {
            "stage": st,
            "centre": dict(centre),
            "ranges": dict(ranges),
            "points": points,
            "n_fitted": len(ok),
            "rs": {key: {kk: vv for kk, vv in r.items() if kk != "beta"} for key, r in rs.items()},
            "optimum": opt,
        }
        doc["stages"].append(stage)
        msg = (
            f"stage {st}: R^2 (J) = {rs['J']['r2']:.4f}, optimum ({opt['method']}) J_rs = {opt['J_rs']:.6g}, "
            f"full model J = {opt['J_full']}, constraints ok: {opt['constraints_ok']}"
        )
        log(msg)
        improved = opt["constraints_ok"] and opt["J_full"] is not None and opt["J_full"] < best["J"]
        gain = (best["J"] - opt["J_full"]) / base["J"] * 100.0 if improved else 0.0
        if improved:
            best = {
                "J": v["J"],
                "design": d_opt,
                "J_1p": v["root_1p"],
                "J_2p": v["root_2p"],
                "stage": st,
                "hub_nbrev": v["hub_nbrev"],
            }
        stage["improvement_pct"] = gain
        if gain < s["stall_pct"]:
            stage["stopped"] = f"improvement {gain:.3g}% < stall_pct {s['stall_pct']:g}%"
            break
        centre = dict(best["design"])
        ranges = {n: r * s["range_shrink"] for n, r in ranges.items()}
    doc["optimum"] = {
        "design": best["design"],
        "stage": best["stage"],
        "J_full": best["J"],
        "J_1p": best["J_1p"],
        "J_2p": best["J_2p"],
        "hub_nbrev": best["hub_nbrev"],
        "frequencies_per_rev": _frequencies(s["aircraft"], best["design"]),
    }
    doc["reduction_pct"] = 100.0 * (base["J"] - best["J"]) / base["J"]
    doc["jobs"] = jobs
    doc["wall_s"] = time.perf_counter() - t0
    return doc


# ============================================================================ plots
def save_plots(doc: dict, out: Path) -> list[str]:
    """response_surface.png, hub_loads.png, residuals.png into ``out`` (atomic); returns the names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sim.vibration import HUB_KEYS
    from tools.vibration_sweep import save_figure

    written = []
    stages = [s for s in doc["stages"] if s.get("rs")]
    names = doc["variables"]
    k = len(names)
    if stages:
        s = stages[0]
        rs = {key: dict(val, beta=list(val["coefficients"].values())) for key, val in s["rs"].items()}
        base = doc["baseline"]
        x_opt = np.array(s["optimum"]["coded"])
        if k >= 2:
            lin = [abs(rs["J"]["coefficients"][f"x{i + 1}"]) for i in range(k)]
            i1, i2 = (int(v) for v in np.argsort(lin)[::-1][:2])
        else:
            i1 = i2 = 0
        a = math.sqrt(k)
        g = np.linspace(-a, a, 121)
        A, B = np.meshgrid(g, g)
        X = np.tile(x_opt, (A.size, 1))
        X[:, i1] = A.ravel()
        if k >= 2:
            X[:, i2] = B.ravel()
        J = predict(rs["J"], X).reshape(A.shape)
        g1 = (predict(rs["J_1p"], X) / base["J_1p"] - 1).reshape(A.shape)
        g2 = (predict(rs["J_2p"], X) / base["J_2p"] - 1).reshape(A.shape)
        fig, ax = plt.subplots(figsize=(7, 6), dpi=100)
        cs = ax.contourf(A, B, J / base["J"], levels=20, cmap="viridis")
        fig.colorbar(cs, ax=ax, label="J_rs / J_0")
        ax.contour(A, B, g1, levels=[0.0], colors="w", linewidths=2)
        ax.contour(A, B, g2, levels=[0.0], colors="orange", linewidths=2, linestyles="--")
        t = np.linspace(0, 2 * np.pi, 200)
        r_tr = math.sqrt(max(k - np.sum(np.delete(x_opt, [i1, i2]) ** 2), 0.0))
        ax.plot(r_tr * np.cos(t), r_tr * np.sin(t), "r:", lw=1.5)
        ax.plot(x_opt[i1], x_opt[i2], "r*", ms=16)
        ax.set_xlabel(f"x ({names[i1]})")
        ax.set_ylabel(f"x ({names[i2]})")
        ax.set_title(
            "stage 1 response surface of J (other variables at the optimum)\nwhite: J_1p = J_1p,0, "
            "orange: J_2p = J_2p,0, red: trust region, star: optimum",
            fontsize=9,
        )
        save_figure(fig, out / "response_surface.png")
        plt.close(fig)
        written.append("response_surface.png")
        fig, axs = plt.subplots(1, len(stages), figsize=(4 * len(stages), 3.5), dpi=100, squeeze=False)
        for ax, st in zip(axs[0], stages, strict=True):
            ax.scatter(st["rs"]["J"]["fitted"], st["rs"]["J"]["residuals"])
            ax.axhline(0.0, color="k", lw=0.8)
            ax.set_xlabel("fitted J")
            ax.set_ylabel("residual")
            ax.set_title(f"stage {st['stage']}: R² {st['rs']['J']['r2']:.4f}", fontsize=9)
        fig.tight_layout()
        save_figure(fig, out / "residuals.png")
        plt.close(fig)
        written.append("residuals.png")
    fig, ax = plt.subplots(figsize=(7, 4), dpi=100)
    w = 0.38
    xb = np.arange(6)
    ax.bar(xb - w / 2, [doc["baseline"]["hub_nbrev"][k_] for k_ in HUB_KEYS], w, label="baseline")
    ax.bar(xb + w / 2, [doc["optimum"]["hub_nbrev"][k_] for k_ in HUB_KEYS], w, label="optimum")
    ax.set_xticks(xb, HUB_KEYS)
    ax.set_ylabel("N_b/rev amplitude (forces / m0Ω²R², moments / m0Ω²R³)")
    ax.set_title(f"{doc['aircraft']}: 4/rev hub loads at mu {doc['condition']['mu']:g}", fontsize=10)
    ax.legend()
    fig.tight_layout()
    save_figure(fig, out / "hub_loads.png")
    plt.close(fig)
    written.append("hub_loads.png")
    return written


# ============================================================================ CLI
def add_arguments(parser) -> None:
    parser.add_argument(
        "config",
        nargs="?",
        metavar="CONFIG.toml",
        help=f"design-study config (default: {DEFAULT_CONFIG.relative_to(ROOT)})",
    )
    parser.add_argument("--workers", type=int, default=2, help="local Dask workers (0: in-process)")
    parser.add_argument("--scheduler", metavar="ADDR", help="an existing Dask scheduler")
    parser.add_argument("--out", metavar="DIR", default="runs/design_study", help="output directory")
    parser.add_argument("--cache", metavar="DIR", help="job cache (default: <out>/cache)")
    parser.add_argument("--json", action="store_true", help="print the JSON document")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args) -> int:
    from rotor_db.atomic import atomic_write_bytes

    cfg = load_study(args.config)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    quiet = args.json
    doc = study(
        cfg,
        args.cache or out / "cache",
        args.workers,
        args.scheduler,
        progress=not args.no_progress,
        log=(lambda m: print(m, file=sys.stderr)) if quiet else print,
    )
    text = json.dumps(doc, indent=1)
    atomic_write_bytes(out / "design_study.json", (text + "\n").encode())
    doc["plots"] = save_plots(doc, out)
    if args.json:
        print(text)
        return 0
    o = doc["optimum"]
    print(f"optimum (stage {o['stage']}): " + ", ".join(f"{n} x {v:.4f}" for n, v in o["design"].items()))
    print(
        f"J: baseline {doc['baseline']['J']:.6g} -> {o['J_full']:.6g} (full model), "
        f"reduction {doc['reduction_pct']:.2f}%; J_1p {o['J_1p']:.5g} (baseline "
        f"{doc['baseline']['J_1p']:.5g}), J_2p {o['J_2p']:.5g} (baseline {doc['baseline']['J_2p']:.5g})"
    )
    print(f"written: {out / 'design_study.json'}, " + ", ".join(str(out / p) for p in doc["plots"]))
    return 0

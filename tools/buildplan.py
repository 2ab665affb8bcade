"""Build configuration and sampling plan of the rotor database (``helisim build-db CONFIG``).

The database is parametrised by flight parameters that are smooth through hover (unlike speed and shaft
angle, singular at V = 0): in hub-wind axes, the in-plane advance ratio ``mu = |v_inplane| / (Omega R)``
(>= 0) and the axial velocity ratio ``mu_z = -v_z / (Omega R)`` (air through the disc along the shaft,
positive DOWN through the disc: climb gives mu_z > 0; same sign as the Pitt–Peters inflow,
``sim/rotor/aeroelastic/inflow.py``), with ``v`` the hub velocity relative to the air in shaft axes. The
plan is a tensor grid of (mu, mu_z) with non-uniform points (denser near hover); it is also reported as
(V [kn], shaft angle [deg]) of steady flight: ``V = Omega R sqrt(mu^2 + mu_z^2)``, ``alpha_s =
-atan2(mu_z, mu)`` (positive nose up / disc aft, the ``steady_hub_motion`` convention; level flight: the
shaft angle; with a climb the same (mu, mu_z) is any combination with the same velocity through the
disc).

Config file (TOML; SI except where the key names a unit) -- see ``rotor_db/data/bo105_default.toml``::

    [aircraft]      config = "bo105" | "side_by_side" | path   (a shipped aircraft by name, or a TOML file
                    relative to the config; default: the shipped Bo-105). For an aircraft with several main
                    rotors the database is that of its reference (anticlockwise) rotor; it serves every
                    rotor of that design, the clockwise ones by mirror symmetry
    [model]         dpsi_deg, n_flap, n_lag, n_torsion, ...   (aeroelastic ModelOptions overrides)
    [plan]          mu = [...], mu_z = [...]     (sample points; or the *_kn / *_deg forms are reported)
    [trim]          targets ("fixed", default: load_factor * m g or thrust_N, and roll_moment_N_m,
                    pitch_moment_N_m; "vehicle": the thrust and hub moments of the level-flight vehicle
                    trim at each condition's mu, ``tools/trimtargets.py``), tol, max_iter,
                    collective_margin_deg (widens the collective range of the database trim only),
                    cyclic_margin_deg (widens both cyclic ranges, theta1s and theta1c, on both sides
                    for the database trim and excitation only; [0, 10] deg, default 0)
    [excitation]    revs_per_period, settle_revs, f_min_rad_s, f_max_rad_s, lines_per_input, odd_harmonics,
                    f_knee_rad_s + lines_below_knee (log then even line spacing),
                    amplitude ratios, per-input amplitudes (u_m_s ... theta1c_deg), seed
    [identification] orders, groups, terms, degree_mu, degree_mu_z, breakpoints_mu, breakpoints_mu_z,
                    penalty_linear, penalty_poles, sigma_min_1_s (pole damping floor),
                    max_nfev, vf_iterations,
                    blade_inertia (bool, default false: fix the in-plane blade-mass inertia term of A1,
                    A1[X,u] = A1[Y,v] = -m_b and A1[X,v] = A1[Y,u] = 0 over the whole envelope, m_b the
                    mass of all blades of the aircraft config; needs terms[1] = true. The specific force
                    along the shaft plane is what the rotor feels as dx' (gravity in tilted trimmed
                    flight makes it steady); velocity lines >= 0.3 rad/s cannot identify s A1 against the
                    aerodynamic derivatives, and a wrong A1 there biases the ROM's vehicle trim),
                    trim_reference ("separate", default: x0 and f0 fitted each on its own;
                    "consistent": fitted jointly so that the model's steady loads at the fitted trim
                    pitches are the sampled trim loads, ``rotor_db.fit._consistent_trim``),
                    relative_weight (>= 0, default 0: each frequency point's relative error counted
                    beside its absolute error in the fit, ``rotor_db.fit.point_weights``),
                    ridge (>= 0, default 0: Tikhonov penalty on the size of each term of the fitted
                    model in its normalised design, ``rotor_db.fit.FitConfig.ridge``),
                    penalty_response (>= 0, default 0: weight of the identified response at each cell
                    centre minus its corners' mean, ``rotor_db.fit.FitConfig.penalty_response``),
                    nonlinear_fraction_max ((0, 1], default 0.5: a condition that fails the
                    two-amplitude linearity check on a larger fraction of its significant pairs is left
                    out of the fit, :data:`NONLINEAR_FRACTION_MAX`)
    [density]       enabled (bool, default true), ratio (second density / rho_db, [0.3, 0.95], default
                    0.8), pitch_step_deg ((0, 3], default 0.5): the database's air-density correction
                    (``tools/densityjob.py``: the full model's periodic loads at the trim and with
                    each hub rate and each pitch stepped, at rho_db and at ratio * rho_db, per
                    condition)
    [output]        file (relative to the config file)

Every key is checked (``sim.config.toml_tables``): an unknown table or key (named with the closest valid
one, before any missing key), a wrong type or a value out of range raises ``ValueError`` naming the file,
the table and the key.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotor_db.model import DENSITY_RATIO_DEFAULT
from sim.config.toml_tables import ConfigError, Table, read_toml

__all__ = [
    "BuildConfig",
    "load_build_config",
    "build_config_from_raw",
    "plan_points",
    "plan_table",
    "INPUT_NAMES",
    "INPUT_UNITS",
    "OUTPUT_NAMES",
    "OUTPUT_UNITS",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "flight_to_steady",
    "KN",
]

KN = 0.514444  # m/s per knot

# the 9 ROM inputs (hub motion in hub-wind shaft axes and the blade-pitch controls) and 6 outputs
INPUT_NAMES = ("u", "v", "w", "p", "q", "r", "theta0", "theta1s", "theta1c")
INPUT_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad", "rad", "rad")
OUTPUT_NAMES = ("X", "Y", "Z", "L", "M", "N")
OUTPUT_UNITS = ("N", "N", "N", "N m", "N m", "N m")
PARAM_NAMES = ("mu", "mu_z")
PARAM_UNITS = ("-", "-")

# per-input amplitude keys of [excitation] (user units) and their conversion to SI
_AMP_KEYS = (
    ("u_m_s", 1.0),
    ("v_m_s", 1.0),
    ("w_m_s", 1.0),
    ("p_deg_s", math.pi / 180),
    ("q_deg_s", math.pi / 180),
    ("r_deg_s", math.pi / 180),
    ("theta0_deg", math.pi / 180),
    ("theta1s_deg", math.pi / 180),
    ("theta1c_deg", math.pi / 180),
)

_SCHEMA = {
    "aircraft": {"config": str},
    "model": {
        "dpsi_deg": float,
        "n_flap": int,
        "n_lag": int,
        "n_torsion": int,
        "n_elements": int,
        "n_aero": int,
        "tip_loss_B": float,
    },
    "plan": {"mu": list, "mu_z": list, "description": str},
    "trim": {
        "targets": str,
        "load_factor": float,
        "thrust_N": float,
        "roll_moment_N_m": float,
        "pitch_moment_N_m": float,
        "tol": float,
        "max_iter": int,
        "collective_margin_deg": float,
        "cyclic_margin_deg": float,
        "rho_kg_m3": float,
        "sound_speed_m_s": float,
        "note": str,
    },
    "excitation": {
        "revs_per_period": int,
        "settle_revs": int,
        "f_min_rad_s": float,
        "f_max_rad_s": float,
        "lines_per_input": int,
        "amplitude_ratios": list,
        "seed": int,
        "odd_harmonics": bool,
        "f_knee_rad_s": float,
        "lines_below_knee": int,
        **{k: float for k, _ in _AMP_KEYS},
    },
    "identification": {
        "orders": list,
        "groups": str,
        "terms": list,
        "degree_mu": int,
        "degree_mu_z": int,
        "breakpoints_mu": list,
        "breakpoints_mu_z": list,
        "penalty_linear": float,
        "penalty_poles": float,
        "sigma_min_1_s": float,
        "max_nfev": int,
        "vf_iterations": int,
        "blade_inertia": bool,
        "trim_reference": str,
        "relative_weight": float,
        "ridge": float,
        "penalty_response": float,
        "nonlinear_fraction_max": float,
    },
    "density": {"enabled": bool, "ratio": float, "pitch_step_deg": float, "note": str},
    "output": {"file": str},
}

NONLINEAR_FRACTION_MAX = 0.5
"""[identification] nonlinear_fraction_max default: a condition whose two-amplitude check fails (the
responses at the two amplitudes differ by more than 5 % of the pair's peak) on more than this fraction of
its significant pairs is not a linear response about its trim (an unstable trim, a limit cycle) and is
left out of the identification; the build report and the provenance name it (``excluded_conditions``)."""

DENSITY_DEFAULTS = {"enabled": True, "ratio": DENSITY_RATIO_DEFAULT, "pitch_step_deg": 0.5}
"""[density] defaults: the correction on, the second density 0.8 rho_db (about 2300 m in the ISA), pitch
differences of 0.5 deg."""


@dataclass(frozen=True)
class BuildConfig:
    """A validated build configuration (SI, radians). ``raw`` is the parsed TOML, ``path`` its file."""

    path: str
    raw: dict
    aircraft: str | None
    model: dict
    mu: tuple
    mu_z: tuple
    trim: dict
    excitation: dict
    amplitudes: tuple  # (9,) per-line amplitude of each input, SI
    identification: dict
    output_file: str | None
    extra: dict = field(default_factory=dict)
    density: dict = field(default_factory=lambda: dict(DENSITY_DEFAULTS))

    def section_hash(self, *names) -> str:
        """SHA-256 (hex) of the canonical JSON of the named raw sections (what a job depends on)."""
        doc = {n: self.raw.get(n, {}) for n in names}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()

    def to_json(self) -> dict:
        return {"path": self.path, "raw": self.raw}


def _err(path, table, key, msg):
    """The error about ``[table] key`` of the build config ``path``, worded like every loader's
    (:mod:`sim.config.toml_tables`: ``<file>: <table>.<key>: <msg>``)."""
    return ConfigError(f"{path}: {table}.{key}: {msg}")


_EXPECTED = {float: "a number", int: "an integer", str: "a string", bool: "true or false", list: "a list"}


def _check_types(path, raw):
    """Every table's keys first (an unknown table or key named with the closest valid one, before any
    value or missing entry is looked at), then the type of every value."""
    top = Table(raw, path)
    top.check_keys(_SCHEMA)
    tables = {name: top.table(name) for name in raw}
    for name, tb in tables.items():
        tb.check_keys(_SCHEMA[name])
    for name, tb in tables.items():
        for key, v in tb.t.items():
            typ = _SCHEMA[name][key]
            ok = (
                (isinstance(v, (int, float)) and not isinstance(v, bool))
                if typ is float
                else (isinstance(v, int) and not isinstance(v, bool))
                if typ is int
                else isinstance(v, typ)
            )
            if not ok:
                raise tb.error(key, f"expected {_EXPECTED[typ]}, got {v!r}")
            if typ is float and not math.isfinite(v):
                raise tb.error(key, f"must be finite, got {v!r}")


def _floats(path, table, key, v, n_min=1, increasing=False, lo=None, hi=None):
    try:
        a = [float(x) for x in v]
    except (TypeError, ValueError):
        raise _err(path, table, key, f"expected a list of numbers, got {v!r}") from None
    if len(a) < n_min:
        raise _err(path, table, key, f"need at least {n_min} values, got {len(a)}")
    if not all(math.isfinite(x) for x in a):
        raise _err(path, table, key, f"values must be finite, got {a}")
    if increasing and any(b <= x for x, b in zip(a[:-1], a[1:], strict=True)):
        raise _err(path, table, key, f"values must be strictly increasing, got {a}")
    if lo is not None and min(a) < lo:
        raise _err(path, table, key, f"values must be >= {lo}, got {min(a)}")
    if hi is not None and max(a) > hi:
        raise _err(path, table, key, f"values must be <= {hi}, got {max(a)}")
    return tuple(a)


def load_build_config(path) -> BuildConfig:
    """Read and validate a build config TOML (see the module docstring)."""
    return build_config_from_raw(read_toml(path, "build config"), Path(path))


def build_config_from_raw(raw: dict, path) -> BuildConfig:
    """Validate an already parsed build config (e.g. the copy stored in a database's provenance,
    ``provenance["build_config"]["contents"]``); ``path`` names it in messages, and relative aircraft and
    output files are resolved against its directory."""
    path = Path(path)
    _check_types(path, raw)
    plan = raw.get("plan", {})
    for k in ("mu", "mu_z"):
        if k not in plan:
            raise _err(path, "plan", k, "missing key (the plan needs both mu and mu_z: lists of sample "
                       "points)")
    mu = _floats(path, "plan", "mu", plan["mu"], 2, True, lo=0.0, hi=0.6)
    mu_z = _floats(path, "plan", "mu_z", plan["mu_z"], 2, True, lo=-0.2, hi=0.2)

    tr = {
        "targets": "fixed",
        "load_factor": 1.0,
        "thrust_N": None,
        "roll_moment_N_m": 0.0,
        "pitch_moment_N_m": 0.0,
        "tol": 1e-3,
        "max_iter": 12,
        "collective_margin_deg": 0.0,
        "cyclic_margin_deg": 0.0,
        "rho_kg_m3": 1.225,
        "sound_speed_m_s": 340.294,
    }
    tr.update({k: v for k, v in raw.get("trim", {}).items() if k != "note"})
    if tr["targets"] not in ("fixed", "vehicle"):
        raise _err(path, "trim", "targets", f"must be 'fixed' or 'vehicle', got {tr['targets']!r}")
    if tr["targets"] == "vehicle":
        given = [k for k in ("load_factor", "thrust_N", "roll_moment_N_m", "pitch_moment_N_m")
                 if k in raw.get("trim", {})]
        if given:
            raise _err(path, "trim", given[0], "is set, but targets = 'vehicle' takes the thrust and hub "
                       "moments from the vehicle trim (tools/trimtargets.py); remove it or use "
                       "targets = 'fixed'")
    for k in ("load_factor", "rho_kg_m3", "sound_speed_m_s", "tol"):
        if not tr[k] > 0:
            raise _err(path, "trim", k, f"must be > 0, got {tr[k]!r}")
    if not 0.0 <= tr["collective_margin_deg"] <= 10.0:
        raise _err(path, "trim", "collective_margin_deg",
                   f"must be in [0, 10], got {tr['collective_margin_deg']!r}")
    if not 0.0 <= tr["cyclic_margin_deg"] <= 10.0:
        raise _err(path, "trim", "cyclic_margin_deg",
                   f"must be in [0, 10] deg, got {tr['cyclic_margin_deg']!r}")
    if tr["thrust_N"] is not None and not tr["thrust_N"] > 0:
        raise _err(path, "trim", "thrust_N", f"must be > 0, got {tr['thrust_N']!r}")

    ex = {
        "revs_per_period": 90,
        "settle_revs": 15,
        "f_min_rad_s": 0.5,
        "f_max_rad_s": 40.0,
        "lines_per_input": 6,
        "amplitude_ratios": [1.0, 0.5],
        "seed": 0,
        "odd_harmonics": False,
        "f_knee_rad_s": None,
        "lines_below_knee": 0,
    }
    exr = dict(raw.get("excitation", {}))
    amps = []
    for k, conv in _AMP_KEYS:
        v = exr.pop(k, None)
        default = {"u_m_s": 0.3, "v_m_s": 0.3, "w_m_s": 0.3}.get(k, 0.5 if k.endswith("deg_s") else 0.15)
        v = default if v is None else v
        if not v > 0:
            raise _err(path, "excitation", k, f"amplitude must be > 0, got {v!r}")
        amps.append(float(v) * conv)
    ex.update(exr)
    for k in ("revs_per_period", "lines_per_input"):
        if ex[k] < 1:
            raise _err(path, "excitation", k, f"must be >= 1, got {ex[k]!r}")
    if ex["settle_revs"] < 0:
        raise _err(path, "excitation", "settle_revs", f"must be >= 0, got {ex['settle_revs']!r}")
    if not 0 < ex["f_min_rad_s"] < ex["f_max_rad_s"]:
        raise _err(
            path,
            "excitation",
            "f_min_rad_s",
            f"need 0 < f_min_rad_s < f_max_rad_s, got {ex['f_min_rad_s']!r}, {ex['f_max_rad_s']!r}",
        )
    if ex["f_knee_rad_s"] is not None:
        from tools.excitation import nominal_lines

        try:
            nominal_lines(ex["f_min_rad_s"], ex["f_max_rad_s"], ex["lines_per_input"], ex["f_knee_rad_s"],
                          ex["lines_below_knee"])
        except ValueError as e:
            raise _err(path, "excitation", "f_knee_rad_s", str(e)) from None
    ratios = _floats(path, "excitation", "amplitude_ratios", ex["amplitude_ratios"], 1, lo=-10.0, hi=10.0)
    if len(set(ratios)) != len(ratios):
        raise _err(path, "excitation", "amplitude_ratios", f"values must differ, got {list(ratios)}")
    if min(abs(r) for r in ratios) < 1e-3 or ratios[0] <= 0.0:
        raise _err(path, "excitation", "amplitude_ratios",
                   f"need |ratio| >= 1e-3 and a positive first ratio (a negative one, -first, makes the "
                   f"antisymmetric pair), got {list(ratios)}")
    ex["amplitude_ratios"] = list(ratios)

    idr = {
        "orders": [[1, 1]],
        "groups": "shared",
        "terms": [True, True, False],
        "degree_mu": 3,
        "degree_mu_z": 3,
        "breakpoints_mu": None,
        "breakpoints_mu_z": None,
        "penalty_linear": 0.0,
        "penalty_poles": 0.0,
        "sigma_min_1_s": 0.0,
        "max_nfev": 60,
        "vf_iterations": 12,
        "blade_inertia": False,
        "trim_reference": "separate",
        "relative_weight": 0.0,
        "ridge": 0.0,
        "penalty_response": 0.0,
        "nonlinear_fraction_max": NONLINEAR_FRACTION_MAX,
    }
    idr.update(raw.get("identification", {}))
    try:
        orders = [tuple(int(v) for v in o) for o in idr["orders"]]
        if not orders or any(len(o) != 2 or min(o) < 0 or sum(o) < 1 for o in orders):
            raise ValueError
    except (TypeError, ValueError):
        raise _err(
            path,
            "identification",
            "orders",
            f"expected a list of [n_real, n_complex] pairs, got {idr['orders']!r}",
        ) from None
    idr["orders"] = [list(o) for o in orders]
    if idr["groups"] not in ("shared", "per-input"):
        raise _err(
            path, "identification", "groups", f"must be 'shared' or 'per-input', got {idr['groups']!r}"
        )
    if len(idr["terms"]) != 3 or not all(isinstance(t, bool) for t in idr["terms"]):
        raise _err(path, "identification", "terms", f"expected 3 booleans (A0, A1, A2), got {idr['terms']!r}")
    if idr["trim_reference"] not in ("separate", "consistent"):
        raise _err(path, "identification", "trim_reference",
                   f"must be 'separate' or 'consistent', got {idr['trim_reference']!r}")
    if idr["blade_inertia"] and not idr["terms"][1]:
        raise _err(path, "identification", "blade_inertia",
                   f"fixes entries of A1, but terms = {idr['terms']!r} does not fit A1 (terms[1] = false)")
    if not 0.0 < idr["nonlinear_fraction_max"] <= 1.0:
        raise _err(path, "identification", "nonlinear_fraction_max",
                   "must be in (0, 1] (a fraction of the significant pairs), got "
                   f"{idr['nonlinear_fraction_max']!r}")
    for k in ("penalty_linear", "penalty_poles", "sigma_min_1_s", "relative_weight", "ridge",
              "penalty_response"):
        if not (math.isfinite(idr[k]) and idr[k] >= 0.0):
            raise _err(path, "identification", k, f"must be finite and >= 0, got {idr[k]!r}")
    for k, pts in (("mu", mu), ("mu_z", mu_z)):
        d = idr[f"degree_{k}"]
        if not 1 <= d <= 5:
            raise _err(path, "identification", f"degree_{k}", f"must be 1..5, got {d!r}")
        bp = idr[f"breakpoints_{k}"]
        if bp is not None:
            bp = _floats(path, "identification", f"breakpoints_{k}", bp, 2, True)
            if abs(bp[0] - pts[0]) > 1e-12 or abs(bp[-1] - pts[-1]) > 1e-12:
                raise _err(
                    path,
                    "identification",
                    f"breakpoints_{k}",
                    f"must start and end at the plan's ends {pts[0]}, {pts[-1]}, got {list(bp)}",
                )
            nb = len(bp) - 1 + d
        else:
            nb = 1 + d
        if nb > len(pts):
            raise _err(
                path,
                "identification",
                f"degree_{k}",
                f"{nb} b-spline coefficients need at least as many sample points; the plan has "
                f"{len(pts)} values of {k} (lower the degree or use fewer breakpoints)",
            )
        idr[f"breakpoints_{k}"] = None if bp is None else list(bp)
    model = dict(raw.get("model", {}))
    aircraft = raw.get("aircraft", {}).get("config")
    from sim.config.aircraft import shipped_aircraft

    if aircraft in (None, "bo105", "default"):
        aircraft = None  # the shipped Bo-105 (sim/config/bo105.toml)
    elif aircraft in shipped_aircraft():
        aircraft = str(shipped_aircraft()[aircraft])  # a shipped aircraft by name (sim/config/NAME.toml)
    else:
        ap = (path.parent / aircraft).resolve()
        if not ap.exists():
            raise _err(path, "aircraft", "config", f"aircraft file {ap} not found")
        aircraft = str(ap)
    out = raw.get("output", {}).get("file")
    if out is not None:
        out = str((path.parent / out).resolve())
    dens = dict(DENSITY_DEFAULTS)
    dens.update({k: v for k, v in raw.get("density", {}).items() if k != "note"})
    if not 0.3 <= dens["ratio"] <= 0.95:
        raise _err(path, "density", "ratio", f"must be in [0.3, 0.95] (rho / rho_db), got {dens['ratio']!r}")
    if not 0.0 < dens["pitch_step_deg"] <= 3.0:
        raise _err(path, "density", "pitch_step_deg",
                   f"must be in (0, 3] deg, got {dens['pitch_step_deg']!r}")
    return BuildConfig(
        density=dens,
        path=str(path.resolve()),
        raw=raw,
        aircraft=aircraft,
        model=model,
        mu=mu,
        mu_z=mu_z,
        trim=tr,
        excitation=ex,
        amplitudes=tuple(amps),
        identification=idr,
        output_file=out,
    )


def plan_points(cfg: BuildConfig) -> np.ndarray:
    """The (L, 2) flight conditions (mu, mu_z) of the plan, mu-major order."""
    return np.array([(m, z) for m in cfg.mu for z in cfg.mu_z], dtype=np.float64)


def flight_to_steady(mu: float, mu_z: float, omega_r: float) -> tuple[float, float]:
    """(speed [m/s], shaft angle [rad]) of the steady condition with hub-wind (mu, mu_z): the hub velocity
    in shaft axes is (mu, 0, -mu_z) Omega R (``steady_hub_motion`` with climb 0 gives exactly that)."""
    V = omega_r * math.hypot(mu, mu_z)
    alpha = -math.atan2(mu_z, mu) if V > 0 else 0.0
    return V, alpha


def plan_table(cfg: BuildConfig, omega_r: float) -> list[dict]:
    """The plan in both parametrisations: rows of mu, mu_z, speed_kn, shaft_angle_deg (of steady
    flight at that hub velocity; +-90 deg = purely axial flow), plus the in-plane speed [kn] and the
    axial velocity through the disc [m/s] (positive down through the disc = climb)."""
    rows = []
    for m, z in plan_points(cfg):
        V, a = flight_to_steady(float(m), float(z), omega_r)
        rows.append(
            {
                "mu": float(m),
                "mu_z": float(z),
                "speed_kn": V / KN,
                "shaft_angle_deg": math.degrees(a),
                "inplane_speed_kn": float(m) * omega_r / KN,
                "through_disc_m_s": float(z) * omega_r,
            }
        )
    return rows

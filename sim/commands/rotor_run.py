"""``helisim rotor-run SCENARIO.toml [--out DIR]``: the isolated aeroelastic rotor with prescribed hub
motion and controls; writes the time history as ``.npz`` and ``.csv`` (units in the column names),
atomically.

Scenario file (all keys with units in their names; see ``scenarios/rotor/hover_collective_step.toml``)::

    [condition]                 # steady flight the hub motion is built on
    speed_kn = 0.0
    shaft_angle_deg = 0.0       # nose up positive = disc tilted aft
    climb_m_s = 0.0             # optional
    rho_kg_m3 = 1.225           # optional
    sound_speed_m_s = 340.294   # optional

    [start]                     # initial state: the periodic steady state of a trim or of fixed controls
    mode = "trim"               # "trim" (needs ct, optional target = "moments"|"flapping") or "controls"
    ct = 0.0049                 # mode "controls": theta0_deg, theta1s_deg, theta1c_deg

    [run]
    duration_s = 1.0
    dpsi_deg = 5.0              # optional azimuth step
    name = "hover_collective_step"   # optional output stem (default: the file name)

    [inputs.theta0_deg]         # increments added to the start controls / steady hub motion
    kind = "step"               # "step" (amplitude, at_s), "sine" (amplitude, freq_hz, phase_deg, start_s),
    amplitude = 1.0             # "doublet" (amplitude, at_s, width_s)
    at_s = 0.2

Inputs may be ``theta0_deg``, ``theta1s_deg``, ``theta1c_deg`` (blade pitch) and the hub angular rates
``p_deg_s``, ``q_deg_s``, ``r_deg_s`` (shaft axes; their angular accelerations follow analytically).
Errors name the file and the key.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from sim.config.toml_tables import ConfigError, Table, read_toml

INPUT_KEYS = ("theta0_deg", "theta1s_deg", "theta1c_deg", "p_deg_s", "q_deg_s", "r_deg_s")
_KIND_KEYS = {
    "step": {"amplitude", "at_s"},
    "sine": {"amplitude", "freq_hz", "phase_deg", "start_s"},
    "doublet": {"amplitude", "at_s", "width_s"},
}
_REQUIRED = {
    "step": {"amplitude", "at_s"},
    "sine": {"amplitude", "freq_hz"},
    "doublet": {"amplitude", "at_s", "width_s"},
}


def add_arguments(parser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO.toml", help="rotor-run scenario file")
    parser.add_argument("--out", metavar="DIR", default=".", help="output directory (default: .)")
    parser.add_argument("--config", metavar="FILE", help="aircraft TOML (default: the shipped Bo-105)")
    parser.add_argument("--json", action="store_true", help="print a machine-readable summary")


class ScenarioError(ConfigError):
    """A rotor-run scenario is malformed (message names the file and the key)."""


def _num(path, key, v, lo=None, hi=None, positive=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ScenarioError(f"{path}: {key} = {v!r} must be a finite number")
    if positive and not v > 0:
        raise ScenarioError(f"{path}: {key} = {v!r} must be positive")
    if lo is not None and v < lo or hi is not None and v > hi:
        raise ScenarioError(f"{path}: {key} = {v!r} must be in [{lo}, {hi}]")
    return float(v)


def _table(top: Table, key: str, allowed, required=()) -> dict:
    """The sub-table ``key`` ({} when absent) after the key check: unknown keys, then missing ones."""
    t = top.table(key) or Table({}, top.path, key, ScenarioError)
    t.check_keys(allowed, required)
    return t.t


class Schedule:
    """An input increment u(t) with its derivative (kinds: step, sine, doublet)."""

    def __init__(self, kind: str, p: dict):
        self.kind, self.p = kind, p

    def value(self, t):
        p, t = self.p, np.asarray(t, dtype=float)
        if self.kind == "step":
            return np.where(t >= p["at_s"], p["amplitude"], 0.0)
        if self.kind == "doublet":
            a, t0, w = p["amplitude"], p["at_s"], p["width_s"]
            return np.where((t >= t0) & (t < t0 + w), a, np.where((t >= t0 + w) & (t < t0 + 2 * w), -a, 0.0))
        ts = p.get("start_s", 0.0)
        arg = 2 * math.pi * p["freq_hz"] * (t - ts)
        ph = math.radians(p.get("phase_deg", 0.0))
        return np.where(t >= ts, p["amplitude"] * (np.sin(arg + ph) - math.sin(ph)), 0.0)

    def rate(self, t):
        p, t = self.p, np.asarray(t, dtype=float)
        if self.kind != "sine":
            return np.zeros_like(t)
        ts = p.get("start_s", 0.0)
        w = 2 * math.pi * p["freq_hz"]
        ph = math.radians(p.get("phase_deg", 0.0))
        return np.where(t >= ts, p["amplitude"] * w * np.cos(w * (t - ts) + ph), 0.0)


def load_scenario(path) -> dict:
    """Parse and validate a rotor-run scenario (module docstring); ``ScenarioError`` names file and key."""
    path = Path(path)
    data = read_toml(path, "scenario file", ScenarioError)
    top = Table(data, path, "", ScenarioError)
    top.check_keys(("condition", "start", "run", "inputs"))
    cond = _table(
        top,
        "condition",
        {"speed_kn", "shaft_angle_deg", "climb_m_s", "rho_kg_m3", "sound_speed_m_s"},
        ("speed_kn",),
    )
    out = {"path": path}
    out["speed_kn"] = _num(path, "condition.speed_kn", cond["speed_kn"], 0.0, 250.0)
    out["shaft_angle_deg"] = _num(
        path, "condition.shaft_angle_deg", cond.get("shaft_angle_deg", 0.0), -30, 30
    )
    out["climb_m_s"] = _num(path, "condition.climb_m_s", cond.get("climb_m_s", 0.0), -30, 30)
    out["rho"] = _num(path, "condition.rho_kg_m3", cond.get("rho_kg_m3", 1.225), positive=True)
    out["a"] = _num(path, "condition.sound_speed_m_s", cond.get("sound_speed_m_s", 340.294), positive=True)
    start = _table(top, "start", {"mode", "ct", "target", "theta0_deg", "theta1s_deg", "theta1c_deg"},
                   ("mode",))
    mode = start["mode"]
    if mode not in ("trim", "controls"):
        raise ScenarioError(f'{path}: start.mode = {mode!r} must be "trim" or "controls"')
    out["mode"] = mode
    if mode == "trim":
        if "ct" not in start:
            raise ScenarioError(f'{path}: start.ct is required with start.mode = "trim"')
        out["ct"] = _num(path, "start.ct", start["ct"], 1e-4, 0.03)
        tgt = start.get("target", "moments")
        if tgt not in ("moments", "flapping"):
            raise ScenarioError(f'{path}: start.target = {tgt!r} must be "moments" or "flapping"')
        out["target"] = tgt
    else:
        for k in ("theta0_deg", "theta1s_deg", "theta1c_deg"):
            if k not in start:
                raise ScenarioError(f'{path}: start.{k} is required with start.mode = "controls"')
            out[k] = _num(path, f"start.{k}", start[k], -30, 30)
    run = _table(top, "run", {"duration_s", "dpsi_deg", "name"}, ("duration_s",))
    out["duration_s"] = _num(path, "run.duration_s", run["duration_s"], positive=True, hi=600.0)
    out["dpsi_deg"] = _num(path, "run.dpsi_deg", run.get("dpsi_deg", 5.0), positive=True, hi=30.0)
    name = run.get("name", path.stem)
    if not isinstance(name, str) or not name or "/" in name:
        raise ScenarioError(f"{path}: run.name = {name!r} must be a plain file stem")
    out["name"] = name
    inputs = top.table("inputs") or Table({}, path, "inputs", ScenarioError)
    inputs.check_keys(INPUT_KEYS)
    sched = {}
    for key in inputs.t:
        ti = inputs.table(key)
        kind = ti.t.get("kind")
        valid = isinstance(kind, str) and kind in _KIND_KEYS
        # the keys of this kind (of any kind while the kind is not valid), then the missing ones
        ti.check_keys({"kind"}.union(*(_KIND_KEYS[k] for k in ([kind] if valid else _KIND_KEYS))),
                      ("kind", *sorted(_REQUIRED[kind] if valid else ())))
        if not valid:
            raise ScenarioError(
                f"{path}: inputs.{key}.kind = {kind!r} must be one of {', '.join(_KIND_KEYS)}"
            )
        t = ti.t
        p = {k: _num(path, f"inputs.{key}.{k}", v) for k, v in t.items() if k != "kind"}
        if kind == "doublet" and p["width_s"] <= 0:
            raise ScenarioError(f"{path}: inputs.{key}.width_s must be positive")
        if kind == "sine" and p["freq_hz"] <= 0:
            raise ScenarioError(f"{path}: inputs.{key}.freq_hz must be positive")
        sched[key] = Schedule(kind, p)
    out["inputs"] = sched
    return out


def write_history(res, nb: int, out_dir: Path, stem: str, meta: dict) -> tuple[Path, Path]:
    """Write a RunResult as ``stem.npz`` (arrays + JSON metadata with units) and ``stem.csv``, atomically."""
    from rotor_db.atomic import atomic_open, atomic_savez
    from sim.rotor.aeroelastic import dynamics as dyn

    out_dir.mkdir(parents=True, exist_ok=True)
    cols = [("t_s", res.t), ("psi_rad", res.psi)]
    for i, (k, u) in enumerate(
        zip(("X", "Y", "Z", "L", "M", "N"), ("N", "N", "N", "N_m", "N_m", "N_m"), strict=False)
    ):
        cols.append((f"hub_{k}_{u}", res.hub[:, i]))
    for i, (k, u) in enumerate(
        zip(("X", "Y", "Z", "L", "M", "N"), ("N", "N", "N", "N_m", "N_m", "N_m"), strict=False)
    ):
        cols.append((f"hub_aero_{k}_{u}", res.hub_aero[:, i]))
    cols.append(("thrust_N", -res.hub[:, 2]))
    cols.append(("power_W", res.hub[:, 5] * res.inputs[:, dyn.IN_OMEGA]))
    for i, k in enumerate(("theta0", "theta1s", "theta1c")):
        cols.append((f"{k}_rad", res.inputs[:, dyn.IN_THETA0 + i]))
    for i, k in enumerate(("p", "q", "r")):
        cols.append((f"hub_{k}_rad_s", res.inputs[:, dyn.IN_OMEGA_HUB + i]))
    for i, k in enumerate(("lambda0", "lambda_s", "lambda_c")):
        cols.append((f"{k}_nd", res.lam[:, i]))
    for b in range(nb):
        for i, (k, u) in enumerate(zip(("flap", "lag", "twist"), ("m", "m", "rad"), strict=False)):
            cols.append((f"tip_{k}_b{b + 1}_{u}", res.tip[:, b, i]))
    names = [c[0] for c in cols]
    table = np.column_stack([c[1] for c in cols]) if len(res) else np.zeros((0, len(cols)))
    csv = out_dir / f"{stem}.csv"
    npz = out_dir / f"{stem}.npz"
    with atomic_open(csv, "w", encoding="utf-8", newline="\n") as f:
        np.savetxt(f, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    arrays = {
        "t_s": res.t,
        "psi_rad": res.psi,
        "hub_N_Nm": res.hub,
        "hub_aero_N_Nm": res.hub_aero,
        "root_loads_blade_frame_N_Nm": res.root,
        "tip_deflection_m_m_rad": res.tip,
        "inflow_nd": res.lam,
        "inputs": res.inputs,
    }
    atomic_savez(npz, **arrays, meta=np.array(json.dumps(meta)))
    return npz, csv


def run(args) -> int:
    from sim.conventions import DEG, kn_to_m_s
    from sim.rotor.aeroelastic import dynamics as dyn
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor, RotorDivergence, input_row
    from sim.rotor.aeroelastic.trim import TrimError, periodic_state, trim_rotor
    from sim.rotor.contract import RotorControls, steady_hub_motion

    sc = load_scenario(args.scenario)
    rotor = AeroelasticRotor(args.config, dpsi_deg=sc["dpsi_deg"])
    hub = steady_hub_motion(
        kn_to_m_s(sc["speed_kn"]),
        sc["shaft_angle_deg"] * DEG,
        rho=sc["rho"],
        a=sc["a"],
        climb=sc["climb_m_s"],
    )
    om = rotor.model.omega
    R = rotor.model.radius
    try:
        if sc["mode"] == "trim":
            thrust = sc["ct"] * hub.rho * math.pi * R * R * (om * R) ** 2
            c0 = trim_rotor(rotor, hub, thrust, target=sc["target"]).controls
        else:
            c0 = RotorControls(sc["theta0_deg"] * DEG, sc["theta1s_deg"] * DEG, sc["theta1c_deg"] * DEG, om)
            periodic_state(rotor, hub, c0)
    except (TrimError, RotorDivergence) as e:
        print(f"helisim rotor-run: error: {sc['path']}: initial state: {e}", file=sys.stderr)
        return 2
    rotor.clock[0] = 0.0
    dt = rotor.dpsi / om
    n = int(math.ceil(sc["duration_s"] / dt - 1e-9))
    t = np.arange(n + 1) * dt
    base = input_row(hub, c0)
    rows = np.repeat(base[None, :], n + 1, axis=0)
    for key, s in sc["inputs"].items():
        if key.endswith("_deg"):
            col = {"theta0_deg": dyn.IN_THETA0, "theta1s_deg": dyn.IN_THETA1S, "theta1c_deg": dyn.IN_THETA1C}[
                key
            ]
            rows[:, col] += s.value(t) * DEG
        else:
            i = "pqr".index(key[0])
            rows[:, dyn.IN_OMEGA_HUB + i] += s.value(t) * DEG
            rows[:, dyn.IN_ALPHA_HUB + i] += s.rate(t) * DEG
    try:
        rotor.check_rows(rows)
    except ValueError as e:
        raise ScenarioError(f"{sc['path']}: [inputs]: {e}") from None
    meta = {
        "scenario": str(sc["path"]),
        "aircraft": rotor.config.name,
        "dpsi_deg": sc["dpsi_deg"],
        "dt_s": dt,
        "start_controls_rad": [c0.theta0, c0.theta1s, c0.theta1c],
        "omega_rad_s": om,
        "frames": "hub loads on the airframe at the hub centre, shaft axes (x fwd, y right, z down); "
        "root loads in each blade frame (radial, lead, up)",
        "units": {
            "t_s": "s",
            "psi_rad": "rad",
            "hub_N_Nm": "N (X,Y,Z), N m (L,M,N)",
            "tip_deflection_m_m_rad": "flap m, lag m, twist rad",
            "inflow_nd": "-",
        },
    }
    out_dir = Path(args.out)
    err = None
    try:
        res = rotor.run_rows(rows, n, dt, check=False)
    except RotorDivergence as e:
        res, err = e.result, e
        meta["error"] = str(e)
    npz, csv = write_history(res, rotor.nb, out_dir, sc["name"], meta)
    if err is not None:
        print(
            f"helisim rotor-run: error: {sc['path']}: {err} (partial history written to {npz})",
            file=sys.stderr,
        )
        return 2
    summary = {
        "npz": str(npz),
        "csv": str(csv),
        "steps": len(res),
        "duration_s": float(res.t[-1]),
        "thrust_N_final": float(-res.hub[-1, 2]),
        "power_W_final": float(res.power[-1]),
        "start_controls_deg": [math.degrees(v) for v in (c0.theta0, c0.theta1s, c0.theta1c)],
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"rotor-run {sc['name']}: {len(res)} steps ({res.t[-1]:.3f} s) written to {npz} and {csv}")
        print(
            f"  start controls: theta0 = {summary['start_controls_deg'][0]:.3f} deg, theta1s = "
            f"{summary['start_controls_deg'][1]:.3f} deg, "
            f"theta1c = {summary['start_controls_deg'][2]:.3f} deg"
        )
        print(
            f"  final thrust {summary['thrust_N_final']:.0f} N, power {summary['power_W_final'] / 1e3:.1f} kW"
        )
    return 0

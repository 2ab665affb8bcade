"""Flight campaigns: a TOML file -> the runs of a sweep over one base scenario and what each run depends on.

A campaign names a base scenario (``sim.scenario``) and what varies: a full-factorial ``[grid]`` (with
``[zip]``, parameters that vary together, e.g. a wind and the airspeed that holds a hover over the ground
in it, as one more axis of the grid, the slowest) and/or seeded random ``[dispersions]``; every run is
that scenario and its aircraft with the run's values applied through the library's own types
(``dataclasses.replace`` on the frozen scenario and aircraft config), never by editing files. The Dask
fan-out, the cache and the results table live in ``tools/batch.py`` (``helisim batch``); this module only
parses, validates and builds the runs and their cache identity.

File layout (user guide: ``docs/campaigns.md``)::

    name, description, scenario (the base scenario file, relative to the campaign file),
    duration_s (optional: every run shortened, as ``helisim fly --duration-s``), rotor ("rom" | "full")
    [zip]          <parameter> = [value, ...]            varied together (equal lengths): one axis
    [grid]         <parameter> = [value, ...]            every combination, the first key varying slowest
    [dispersions]  samples, seed, <parameter> = {distribution = "uniform", low, high}
                   | {distribution = "normal", mean, sd, low?, high?}   (truncated to [low, high])
                   | {distribution = "integers", low, high}             (uniform on low .. high)
                   | {distribution = "choice", values = [...], weights?}
    [outputs]      formats (["npz"]), decimation (the scenario's), channels ("vehicle" | "all" | [names])
    [plots]        channels = [...], figures = [...]      (``helisim batch --plots``)

With both a grid and dispersions every grid point flies the same ``samples`` draws (common random numbers:
the difference between grid points is not blurred by different draws); each parameter has its own random
stream (``numpy`` PCG64 seeded with the seed and the parameter's name), so adding a parameter does not
change the others' draws. A parameter is varied in one place only.

Parameters (:data:`PARAMETERS`; values in the unit of the name): ``mass_kg`` (gross mass, the inertias are
kept), ``cg_x_m`` / ``cg_y_m`` (centre of gravity forward / right of the aircraft data's reference point),
``altitude_m`` (the initial altitude; the scenario's altitude targets, altitude stop limits and altitude
``range`` / ``mean`` expectations move with it), ``temperature_deviation_k`` (ISA + dT), ``wind_speed_kn``,
``wind_from_deg`` (steady wind; the other from the base scenario), ``turbulence_wind_20ft_kn`` (Dryden
intensity, MIL-F-8785C: light 15, moderate 30, severe 45 kn; switches the turbulence on),
``turbulence_seed``, ``input_scale`` (a factor on the amplitude of every scheduled input),
``speed_kn``, ``climb_fpm``, ``heading_deg`` (the initial condition; heading targets move with the
heading) and ``rotor`` ("rom" | "full").

A run whose values make no valid flight (e.g. a scaled input beyond its travel, a climb faster than the
speed) is built with its ``error`` set: it becomes a failed row, the others fly.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim.config.toml_tables import ConfigError, check_keys, closest_key, read_toml
from sim.conventions import DEG, FPM, KT

__all__ = [
    "CampaignError",
    "Parameter",
    "PARAMETERS",
    "Distribution",
    "Campaign",
    "Run",
    "Outputs",
    "Plots",
    "FIGURES",
    "load_campaign",
    "parse_campaign",
    "apply_values",
    "run_figures",
    "campaigns_dir",
    "shipped_campaigns",
]


class CampaignError(ConfigError):
    """A campaign file is invalid; the message names the file and the dotted key."""


# ------------------------------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class Parameter:
    """A quantity a campaign can vary: its name (unit in the name), range [lo, hi] in that unit (``None``:
    relative bounds of :meth:`bounds`), whether it is an integer or one of ``choices``, and what it is."""

    name: str
    lo: float | None
    hi: float | None
    description: str
    integer: bool = False
    choices: tuple[str, ...] = ()

    def bounds(self, aircraft) -> tuple[float, float]:
        """[lo, hi] in the parameter's unit (the gross mass: 0.5 .. 1.5 times the aircraft's)."""
        if self.name == "mass_kg":
            m = float(aircraft.vehicle.mass)
            return 0.5 * m, 1.5 * m
        return float(self.lo), float(self.hi)


PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("mass_kg", None, None, "gross mass [kg] (0.5 .. 1.5 times the aircraft's; inertias kept)"),
    Parameter("cg_x_m", -1.0, 1.0, "centre of gravity forward of the aircraft data's reference point [m]"),
    Parameter("cg_y_m", -1.0, 1.0, "centre of gravity right of the aircraft data's reference point [m]"),
    Parameter("altitude_m", -400.0, 6000.0, "initial altitude [m] (ISA pressure altitude)"),
    Parameter("temperature_deviation_k", -60.0, 60.0, "ISA temperature deviation dT [K]"),
    Parameter("wind_speed_kn", 0.0, 80.0, "steady wind speed [kn]"),
    Parameter("wind_from_deg", -360.0, 360.0, "direction the steady wind blows from [deg]"),
    Parameter("turbulence_wind_20ft_kn", 0.0, 100.0, "Dryden turbulence intensity: the wind at 20 ft [kn]"),
    Parameter("turbulence_seed", 0.0, 2.0**32 - 1.0, "seed of the turbulence noise", integer=True),
    Parameter("input_scale", -10.0, 10.0, "factor on the amplitude of every scheduled input [-]"),
    Parameter("speed_kn", 0.0, 200.0, "initial airspeed [kn]"),
    Parameter("climb_fpm", -4000.0, 4000.0, "initial climb rate [ft/min]"),
    Parameter("heading_deg", -360.0, 360.0, "initial heading [deg]"),
    Parameter("rotor", None, None, "main-rotor model", choices=("rom", "full")),
)}


@dataclass(frozen=True)
class Distribution:
    """A dispersion of one parameter: ``kind`` uniform (low, high), normal (mean, sd, truncated to
    [low, high]), integers (low .. high) or choice (values, weights)."""

    kind: str
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    sd: float | None = None
    values: tuple = ()
    weights: tuple = ()

    def draw(self, rng: np.random.Generator, n: int) -> list:
        if self.kind == "uniform":
            return [float(v) for v in rng.uniform(self.low, self.high, n)]
        if self.kind == "integers":
            return [int(v) for v in rng.integers(int(self.low), int(self.high), n, endpoint=True)]
        if self.kind == "choice":
            p = None if not self.weights else np.asarray(self.weights, float) / np.sum(self.weights)
            idx = rng.choice(len(self.values), size=n, p=p)
            return [self.values[i] for i in idx]
        # normal, truncated to [low, high] by the inverse CDF (one uniform draw per sample: deterministic)
        from scipy.special import ndtr, ndtri

        a = ndtr((self.low - self.mean) / self.sd) if self.low is not None else 0.0
        b = ndtr((self.high - self.mean) / self.sd) if self.high is not None else 1.0
        u = rng.uniform(a, b, n)
        x = self.mean + self.sd * ndtri(u)
        lo = -math.inf if self.low is None else self.low
        hi = math.inf if self.high is None else self.high
        return [float(min(max(v, lo), hi)) for v in x]


_CHANNELS_VEHICLE_EXTRA = ("rom_mu", "rom_mu_z", "rom_wind_azimuth", "rom_envelope", "rom_ct", "rom_ct_slow")
"""Rotor channels kept with ``channels = "vehicle"`` (the ROM's flight parameters and envelope check)."""


@dataclass(frozen=True)
class Outputs:
    """What each run writes under ``runs/<id>/``: ``formats``, every ``decimation``-th frame, ``channels``
    ("vehicle": the vehicle channels and the ROM's envelope channels, "all", or a tuple of names)."""

    formats: tuple[str, ...] = ("npz",)
    decimation: int = 1
    channels: str | tuple[str, ...] = "vehicle"

    def select(self, names) -> list[int]:
        """Indices of the kept channels among ``names``."""
        if self.channels == "all":
            return list(range(len(names)))
        if self.channels == "vehicle":
            from sim.io.frame import vehicle_schema

            keep = set(vehicle_schema().names) | set(_CHANNELS_VEHICLE_EXTRA)
            return [i for i, n in enumerate(names) if n in keep]
        want = ("t",) + tuple(c for c in self.channels if c != "t")
        missing = [c for c in want if c not in names]
        if missing:
            raise ValueError(f"outputs.channels: no channel {missing[0]!r} in this run's record")
        return [list(names).index(c) for c in want]


@dataclass(frozen=True)
class Plots:
    """``helisim batch --plots``: the envelope across runs of each of ``channels`` against time, each of
    ``figures`` against every varied numeric parameter."""

    channels: tuple[str, ...] = ("alt", "airspeed", "phi", "theta", "power")
    figures: tuple[str, ...] = ("alt_min_m", "roll_max_deg", "power_max_kw")


# ------------------------------------------------------------------------------------------ figures
FIGURES: dict[str, str] = {
    "duration_flown_s": "simulated time flown [s]",
    "alt_final_m": "altitude at the end [m]",
    "alt_min_m": "lowest altitude [m]",
    "alt_max_m": "highest altitude [m]",
    "alt_change_m": "altitude at the end minus at the start [m]",
    "drift_m": "horizontal distance from the start point at the end [m]",
    "airspeed_final_kn": "airspeed at the end [kn]",
    "airspeed_max_kn": "highest airspeed [kn]",
    "roll_max_deg": "largest |roll| [deg]",
    "pitch_max_deg": "largest |pitch| [deg]",
    "roll_excursion_deg": "largest |roll - roll at the start| (the trim's) [deg]",
    "pitch_excursion_deg": "largest |pitch - pitch at the start| (the trim's) [deg]",
    "heading_change_deg": "heading at the end minus at the start, wrapped to +-180 [deg]",
    "rate_max_deg_s": "largest |p|, |q|, |r| [deg/s]",
    "load_factor_max": "largest normal load factor -az/g [-]",
    "load_factor_min": "smallest normal load factor -az/g [-]",
    "power_mean_kw": "mean main plus tail rotor shaft power [kW]",
    "power_max_kw": "highest main plus tail rotor shaft power [kW]",
    "thrust_max_n": "highest hub thrust -hub_Z [N]",
    "collective_min": "lowest collective lever position [-]",
    "collective_max": "highest collective lever position [-]",
    "stick_lon_min": "lowest longitudinal stick [-]",
    "stick_lon_max": "highest longitudinal stick [-]",
    "stick_lat_min": "lowest lateral stick [-]",
    "stick_lat_max": "highest lateral stick [-]",
    "pedal_min": "lowest pedal [-]",
    "pedal_max": "highest pedal [-]",
    "trim_collective_deg": "trim main-rotor collective theta0 [deg]",
    "trim_theta1s_deg": "trim longitudinal cyclic [deg]",
    "trim_theta1c_deg": "trim lateral cyclic [deg]",
    "trim_tail_deg": "trim tail-rotor collective [deg]",
    "trim_pitch_deg": "trim pitch attitude [deg]",
    "trim_roll_deg": "trim roll attitude [deg]",
    "trim_power_kw": "trim power, main plus tail rotor [kW]",
    "out_of_envelope_s": "time the rotor was outside its database's range [s]",
    "ct_min": "lowest thrust coefficient of the ROM (low-passed) [-]",
    "ct_max": "highest thrust coefficient of the ROM (low-passed) [-]",
}
"""The summary figures of every run (columns of ``runs.parquet``): name -> meaning [unit]."""

_ENVELOPE_BITS = ((0, "mu"), (1, "mu_z"), (8, "air density"), (9, "thrust coefficient"))


def run_figures(names, rows: np.ndarray, summary: dict | None = None) -> dict[str, Any]:
    """The :data:`FIGURES` of a flown record ``rows`` (n, len(names)) (NaN where a channel is missing or the
    record is empty) and, with the flight ``summary``, the trim figures; plus ``envelope_limits``: which
    database limits the rotor crossed (e.g. "mu_z, thrust coefficient"; "" inside)."""
    names = list(names)
    data = np.asarray(rows, float)
    nan = float("nan")
    out: dict[str, Any] = dict.fromkeys(FIGURES, nan)

    def col(n):
        return data[:, names.index(n)] if n in names and len(data) else None

    t, alt = col("t"), col("alt")
    if t is not None:
        out["duration_flown_s"] = float(t[-1] - t[0])
    if alt is not None:
        out.update(alt_final_m=float(alt[-1]), alt_min_m=float(alt.min()), alt_max_m=float(alt.max()),
                   alt_change_m=float(alt[-1] - alt[0]))
    xn, ye = col("x_n"), col("y_e")
    if xn is not None and ye is not None:
        out["drift_m"] = float(math.hypot(xn[-1] - xn[0], ye[-1] - ye[0]))
    v = col("airspeed")
    if v is not None:
        out.update(airspeed_final_kn=float(v[-1] / KT), airspeed_max_kn=float(v.max() / KT))
    for n, key in (("phi", "roll"), ("theta", "pitch")):
        c = col(n)
        if c is not None:
            out[f"{key}_max_deg"] = float(np.abs(c).max() / DEG)
            out[f"{key}_excursion_deg"] = float(np.abs(c - c[0]).max() / DEG)
    psi = col("psi")
    if psi is not None:
        out["heading_change_deg"] = float(math.remainder(psi[-1] - psi[0], 2 * math.pi) / DEG)
    rates = [c for c in (col("p"), col("q"), col("r")) if c is not None]
    if rates:
        out["rate_max_deg_s"] = float(max(np.abs(c).max() for c in rates) / DEG)
    az = col("az")
    if az is not None:
        nz = -az / 9.80665
        out.update(load_factor_max=float(nz.max()), load_factor_min=float(nz.min()))
    pw = col("power")
    if pw is not None:
        out.update(power_mean_kw=float(pw.mean() / 1e3), power_max_kw=float(pw.max() / 1e3))
    hz = col("hub_Z")
    if hz is not None:
        out["thrust_max_n"] = float((-hz).max())
    for n in ("collective", "stick_lon", "stick_lat", "pedal"):
        c = col(n)
        if c is not None:
            out[f"{n}_min"], out[f"{n}_max"] = float(c.min()), float(c.max())
    flag = col("out_of_envelope")
    limits = ""
    if flag is not None:
        dt = float(summary.get("dt_s", nan)) if summary else (float(t[1] - t[0]) if len(t) > 1 else nan)
        out["out_of_envelope_s"] = float(np.count_nonzero(flag > 0.5) * dt)
        bits = col("rom_envelope")
        if bits is not None:
            m = int(np.bitwise_or.reduce(bits[np.isfinite(bits)].astype(np.int64))) if len(bits) else 0
            limits = ", ".join(name for b, name in _ENVELOPE_BITS if m >> b & 1)
        elif np.any(flag > 0.5):
            limits = "envelope"
    ct = col("rom_ct_slow")
    if ct is not None:
        ct = ct[np.isfinite(ct) & (ct > 0.0)]  # 0: not computed yet (the first row, before the rotor starts)
        if len(ct):
            out.update(ct_min=float(ct.min()), ct_max=float(ct.max()))
    trim = (summary or {}).get("trim") or {}
    for key, tk in (("trim_collective_deg", "theta0_deg"), ("trim_theta1s_deg", "theta1s_deg"),
                    ("trim_theta1c_deg", "theta1c_deg"), ("trim_tail_deg", "theta0_tail_deg"),
                    ("trim_pitch_deg", "pitch_deg"), ("trim_roll_deg", "roll_deg")):
        if tk in trim:
            out[key] = float(trim[tk])
    if "power_kw" in trim:
        out["trim_power_kw"] = float(trim["power_kw"])
    out["envelope_limits"] = limits
    return out


# ------------------------------------------------------------------------------------------ the campaign
@dataclass(frozen=True)
class Run:
    """One flight of a campaign: ``index`` (0-based, in campaign order), ``run_id``, the varied ``values``
    (parameter name -> value in the name's unit), the ``scenario`` and ``aircraft`` to fly, the
    ``rotor_aircraft`` the rotor model is built for (the base aircraft: a mass or CG variant flies the
    database of the nominal aircraft, and is checked against its range), the ``rotor`` kind, and
    ``error`` (the run's values make no valid flight: it is a failed row without flying)."""

    index: int
    run_id: str
    values: dict
    scenario: Any
    aircraft: Any
    rotor_aircraft: Any
    rotor: str
    error: str | None = None

    def key_spec(self, outputs: Outputs) -> dict:
        """Everything the run's result depends on besides the code, the rotor database and the libraries
        (``tools.batch`` adds those and hashes it with ``tools.jobcache.job_key``): the scenario and the
        aircraft as flown (their content, not their file names), the rotor kind, the recorded channels
        and decimation."""
        sc = self.scenario
        doc = {"scenario": _canon(sc, skip=("path", "aircraft", "description", "expected")),
               "aircraft": _canon(self.aircraft, skip=("path",)),
               "rotor_aircraft": _canon(self.rotor_aircraft, skip=("path",)),
               "rotor": self.rotor,
               "outputs": {"decimation": outputs.decimation, "channels": list(outputs.channels)
                           if not isinstance(outputs.channels, str) else outputs.channels},
               "error": self.error}
        gains = getattr(getattr(sc, "pilot", None), "gains", None)
        if gains not in (None, "default", "designed"):  # a gains file of the user: its content
            doc["gains_sha256"] = hashlib.sha256(Path(gains).read_bytes()).hexdigest()
        return doc


@dataclass(frozen=True)
class Campaign:
    """A validated campaign file (see the module docstring). Build with :func:`load_campaign`."""

    path: str
    name: str
    description: str
    scenario: Any
    aircraft: Any
    duration: float | None
    rotor: str | None
    grid: dict = field(default_factory=dict)
    zipped: dict = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    dispersions: dict = field(default_factory=dict)
    outputs: Outputs = Outputs()
    plots: Plots = Plots()

    @property
    def varied(self) -> tuple[str, ...]:
        """The varied parameters: the zipped ones, the grid's, then the dispersions', in file order."""
        return tuple(self.zipped) + tuple(self.grid) + tuple(self.dispersions)

    @property
    def n_runs(self) -> int:
        n = math.prod(len(v) for v in self.grid.values()) if self.grid else 1
        n *= len(next(iter(self.zipped.values()))) if self.zipped else 1
        return n * (self.samples if self.dispersions else 1)

    def points(self) -> list[dict]:
        """The varied values of every run, in campaign order."""
        axes = list(self.grid.values())
        names = list(self.grid)
        if self.zipped:
            axes.insert(0, list(zip(*self.zipped.values(), strict=True)))
        grid = []
        for combo in itertools.product(*axes):
            point = dict(zip(self.zipped, combo[0], strict=True)) if self.zipped else {}
            point.update(zip(names, combo[1:] if self.zipped else combo, strict=True))
            grid.append(point)
        if not self.dispersions:
            return grid
        draws = {}
        for name, dist in self.dispersions.items():
            ss = np.random.SeedSequence([int(self.seed), zlib.crc32(name.encode())])
            draws[name] = dist.draw(np.random.Generator(np.random.PCG64(ss)), self.samples)
        return [dict(g, **{n: draws[n][s] for n in self.dispersions})
                for g in grid for s in range(self.samples)]

    def runs(self, default_rotor: str | None = None) -> list[Run]:
        """Every :class:`Run`. The rotor of a run: its ``rotor`` value if varied, else ``default_rotor``
        (``helisim batch --rotor``), else the campaign file's, else the scenario's, else the ROM."""
        base = self.scenario
        if self.duration is not None:
            base = base.with_overrides(duration=self.duration)
        fallback = default_rotor or self.rotor or base.rotor or "rom"
        width = max(4, len(str(self.n_runs - 1)))
        out = []
        for i, values in enumerate(self.points()):
            rotor = values.get("rotor", fallback)
            run_id = f"r{i:0{width}d}"
            try:
                sc, ac = apply_values(base, self.aircraft, values)
                err = None
            except (ValueError, ConfigError) as e:
                sc, ac, err = base, self.aircraft, f"invalid variant: {e}"
            out.append(Run(i, run_id, dict(values), dataclasses.replace(sc, rotor=rotor), ac, self.aircraft,
                           rotor, err))
        return out


def _canon(obj, skip=()):
    """Plain JSON of a frozen config or scenario (dataclass fields by name, with the class name; floats by
    repr, so equal values give equal keys and different ones different keys)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        d = {"__type__": type(obj).__name__}
        for f in dataclasses.fields(obj):
            if f.name not in skip:
                d[f.name] = _canon(getattr(obj, f.name))
        return d
    if isinstance(obj, np.ndarray):
        return [_canon(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [_canon(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): _canon(v) for k, v in obj.items()}
    if isinstance(obj, (float, np.floating)):
        return repr(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ------------------------------------------------------------------------------------------ applying
def apply_values(scenario, aircraft, values: dict):
    """``(scenario, aircraft)`` with the campaign values applied (module docstring); raises
    ``ValueError`` (``ScenarioError``, ``ConfigError``) when they make no valid flight."""
    from sim.scenario import ScenarioError, Turbulence

    sc, ac = scenario, aircraft
    v = dict(values)
    veh = {}
    if "mass_kg" in v:
        veh["mass"] = float(v["mass_kg"])
    if "cg_x_m" in v:
        veh["cg_offset_x"] = float(v["cg_x_m"])
    if "cg_y_m" in v:
        veh["cg_offset_y"] = float(v["cg_y_m"])
    if veh:
        ac = dataclasses.replace(ac, vehicle=dataclasses.replace(ac.vehicle, **veh))
        from sim.airframe import blade_mass_properties

        mb = blade_mass_properties(ac).mass
        if ac.vehicle.mass <= 1.5 * mb:
            raise ScenarioError(f"mass_kg {ac.vehicle.mass:g} kg is not above 1.5 times the blades' "
                                f"{mb:.1f} kg")
    ini = {}
    if "speed_kn" in v:
        ini["speed"] = float(v["speed_kn"]) * KT
    if "climb_fpm" in v:
        ini["climb_rate"] = float(v["climb_fpm"]) * FPM
    if "heading_deg" in v:
        ini["heading"] = float(v["heading_deg"]) * DEG
    dh = 0.0
    if "altitude_m" in v:
        ini["altitude"] = float(v["altitude_m"])
        dh = ini["altitude"] - sc.initial.altitude
    dpsi = ini["heading"] - sc.initial.heading if "heading" in ini else 0.0
    changes: dict[str, Any] = {}
    if ini:
        ic = dataclasses.replace(sc.initial, **ini)
        if ic.speed > 0 and abs(ic.climb_rate) > ic.speed:
            raise ScenarioError(f"initial climb rate {ic.climb_rate / FPM:.0f} ft/min is faster than the "
                                f"airspeed {ic.speed / KT:g} kn")
        changes["initial"] = ic
    if dh or dpsi:
        changes.update(_moved_targets(sc, dh, dpsi))
    if "temperature_deviation_k" in v:
        changes["temperature_deviation"] = float(v["temperature_deviation_k"])
    if "wind_speed_kn" in v or "wind_from_deg" in v:
        wn, we, wd = sc.wind_ned
        speed = math.hypot(wn, we)
        frm = math.atan2(-we, -wn) if speed > 0 else 0.0
        speed = float(v.get("wind_speed_kn", speed / KT)) * KT
        frm = float(v["wind_from_deg"]) * DEG if "wind_from_deg" in v else frm
        changes["wind_ned"] = (-speed * math.cos(frm), -speed * math.sin(frm), wd)
    if "turbulence_wind_20ft_kn" in v or "turbulence_seed" in v:
        tb = sc.turbulence
        if tb is None and "turbulence_wind_20ft_kn" not in v:
            raise ScenarioError("turbulence_seed: the scenario has no turbulence (vary "
                                "turbulence_wind_20ft_kn too)")
        w20 = float(v["turbulence_wind_20ft_kn"]) * KT if "turbulence_wind_20ft_kn" in v else tb.wind_20ft
        seed = int(v["turbulence_seed"]) if "turbulence_seed" in v else (tb.seed if tb else 0)
        changes["turbulence"] = Turbulence(w20, seed)
    if "input_scale" in v:
        changes["inputs"] = tuple(_scaled_input(item, float(v["input_scale"]), i)
                                  for i, item in enumerate(sc.inputs))
    if changes:
        sc = dataclasses.replace(sc, **changes)
    return sc, ac


def _moved_targets(sc, dh: float, dpsi: float) -> dict:
    """The scenario's absolute altitude and heading quantities moved with the initial altitude (``dh``
    [m]) and heading (``dpsi`` [rad]): pilot targets, altitude stop limits, altitude expectations of kind
    range and mean (the other kinds are differences)."""
    out = {}
    if sc.pilot is not None:
        phases = []
        for ph in sc.pilot.phases:
            tgs = []
            for tg in ph.targets:
                d = dh if tg.quantity == "altitude" else dpsi if tg.quantity == "heading" else 0.0
                if d and tg.value is not None:
                    tg = dataclasses.replace(tg, value=tg.value + d)
                if d and tg.values:
                    tg = dataclasses.replace(tg, values=tuple(x + d for x in tg.values))
                tgs.append(tg)
            phases.append(dataclasses.replace(ph, targets=tuple(tgs)))
        out["pilot"] = dataclasses.replace(sc.pilot, phases=tuple(phases))
    if dh:
        st = sc.stop
        out["stop"] = dataclasses.replace(
            st, altitude_below=None if st.altitude_below is None else st.altitude_below + dh,
            altitude_above=None if st.altitude_above is None else st.altitude_above + dh)
        ex = []
        for e in sc.expect:
            if e.channel == "alt" and e.kind in ("range", "mean"):
                e = dataclasses.replace(e, lo=None if e.lo is None else e.lo + dh,
                                        hi=None if e.hi is None else e.hi + dh)
            ex.append(e)
        out["expect"] = tuple(ex)
    return out


def _scaled_input(item, k: float, i: int):
    """A scheduled input with its amplitude (or table values) times ``k``, within the travel the scenario
    parser allows (inceptors 2, blade pitches 20 deg)."""
    from sim.pilot import PITCH_CHANNELS, Table
    from sim.scenario import ScenarioError

    sch = item.schedule
    if isinstance(sch, Table):
        sch = dataclasses.replace(sch, values=tuple(k * x for x in sch.values))
        peak = max((abs(x) for x in sch.values), default=0.0)
    else:
        sch = dataclasses.replace(sch, amplitude=k * sch.amplitude)
        peak = abs(sch.amplitude)
    pitch = item.channel in PITCH_CHANNELS
    limit = 20.0 * DEG if pitch else 2.0
    if peak > limit * (1 + 1e-12):
        shown = f"{peak / DEG:.3g} deg" if pitch else f"{peak:.3g}"
        raise ScenarioError(f"inputs[{i}] ({item.channel}): input_scale {k:g} makes the amplitude {shown}, "
                            f"beyond the {'20 deg' if pitch else '2 (full travel)'} allowed")
    return dataclasses.replace(item, schedule=sch)


# ------------------------------------------------------------------------------------------ parsing
def _describe(v) -> str:
    return repr(v) if isinstance(v, str) else f"{type(v).__name__} {v!r}"


def _check_keys(table: dict, allowed, required, path: str, prefix: str) -> None:
    """Unknown keys (named with the closest valid one) before missing ones, file and dotted key in every
    message (:func:`sim.config.toml_tables.check_keys`)."""
    check_keys(table, allowed, required, path=path, prefix=prefix.rstrip("."), error=CampaignError)


def _value(p: Parameter, v, path: str, key: str, aircraft):
    """One value of parameter ``p`` checked for type and range; returns it (int, float or str)."""
    if p.choices:
        if not isinstance(v, str) or v not in p.choices:
            raise CampaignError(f"{path}: {key}: {_describe(v)} is not one of {', '.join(p.choices)}")
        return v
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CampaignError(f"{path}: {key}: expected a number, got {_describe(v)}")
    if p.integer and not isinstance(v, int):
        raise CampaignError(f"{path}: {key}: expected an integer, got {v!r}")
    if not math.isfinite(float(v)):
        raise CampaignError(f"{path}: {key}: value {v!r} is not finite")
    lo, hi = p.bounds(aircraft)
    if not lo <= v <= hi:
        raise CampaignError(f"{path}: {key}: value {v!r} is out of range [{lo:g}, {hi:g}] ({p.description})")
    return int(v) if p.integer else float(v)


def _number(t: dict, k: str, path: str, prefix: str, default=None, lo=None, hi=None, integer=False):
    v = t.get(k, default)
    if k not in t and default is not None:
        return default
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        raise CampaignError(f"{path}: {prefix}{k}: expected {'an integer' if integer else 'a number'}, got "
                            f"{_describe(v)}")
    if not math.isfinite(float(v)) or (lo is not None and v < lo) or (hi is not None and v > hi):
        raise CampaignError(f"{path}: {prefix}{k}: value {v!r} is out of range [{lo:g}, {hi:g}]")
    return v


def _distribution(p: Parameter, t, path: str, key: str, aircraft) -> Distribution:
    if not isinstance(t, dict):
        raise CampaignError(f"{path}: {key}: expected a table {{distribution = ...}}, got {_describe(t)}")
    kinds = {"uniform": ({"distribution", "low", "high"}, {"low", "high"}),
             "normal": ({"distribution", "mean", "sd", "low", "high"}, {"mean", "sd"}),
             "integers": ({"distribution", "low", "high"}, {"low", "high"}),
             "choice": ({"distribution", "values", "weights"}, {"values"})}
    kind = t.get("distribution")
    if kind not in kinds:
        near = closest_key(str(kind), kinds)
        hint = f"; did you mean {near!r}?" if near else ""
        raise CampaignError(f"{path}: {key}.distribution: {_describe(kind)} is not one of "
                            f"{', '.join(kinds)}{hint}")
    allowed, required = kinds[kind]
    _check_keys(t, allowed, required, path, key + ".")
    if kind == "choice":
        vals = t["values"]
        if not isinstance(vals, list) or not vals:
            raise CampaignError(f"{path}: {key}.values: expected a non-empty list, got {_describe(vals)}")
        vals = tuple(_value(p, x, path, f"{key}.values[{i}]", aircraft) for i, x in enumerate(vals))
        w = t.get("weights", [])
        if w:
            if not isinstance(w, list) or len(w) != len(vals):
                raise CampaignError(f"{path}: {key}.weights: expected {len(vals)} weights, one per value")
            for i, x in enumerate(w):
                _number({"w": x}, "w", path, f"{key}.weights[{i}]", lo=0.0, hi=math.inf)
            if sum(w) <= 0:
                raise CampaignError(f"{path}: {key}.weights: the weights must not all be zero")
        return Distribution("choice", values=vals, weights=tuple(float(x) for x in w))
    if p.choices:
        raise CampaignError(f"{path}: {key}.distribution: {p.name} takes distribution = \"choice\"")
    if p.integer and kind != "integers" or kind == "integers" and not p.integer:
        want = '"integers" or "choice"' if p.integer else '"uniform", "normal" or "choice"'
        raise CampaignError(f"{path}: {key}.distribution: {p.name} takes {want}")
    if kind == "normal":
        mean = _value(p, t["mean"], path, f"{key}.mean", aircraft)
        sd = _number(t, "sd", path, key + ".", lo=0.0, hi=math.inf)
        if sd <= 0:
            raise CampaignError(f"{path}: {key}.sd: must be > 0")
        lo_b, hi_b = p.bounds(aircraft)
        low = _value(p, t["low"], path, f"{key}.low", aircraft) if "low" in t else lo_b
        high = _value(p, t["high"], path, f"{key}.high", aircraft) if "high" in t else hi_b
        if not low < high:
            raise CampaignError(f"{path}: {key}: low {low:g} must be below high {high:g}")
        return Distribution("normal", low=low, high=high, mean=mean, sd=float(sd))
    low = _value(p, t["low"], path, f"{key}.low", aircraft)
    high = _value(p, t["high"], path, f"{key}.high", aircraft)
    if not low < high:
        raise CampaignError(f"{path}: {key}: low {low:g} must be below high {high:g}")
    return Distribution(kind, low=low, high=high)


def parse_campaign(doc: dict, path: str | Path = "<campaign>") -> Campaign:
    """Validate a campaign TOML document (already parsed) into a :class:`Campaign`; ``path`` names the file
    in errors and anchors the base scenario's relative path."""
    from sim.config.aircraft import load_aircraft
    from sim.io.frame import vehicle_schema
    from sim.io.record import FORMATS
    from sim.scenario import ROTORS, load_scenario

    spath = str(path)
    base_dir = Path(spath).parent
    _check_keys(doc, {"name", "description", "scenario", "duration_s", "rotor", "grid", "zip", "dispersions",
                      "outputs", "plots"}, ("description", "scenario"), spath, "")
    name = doc.get("name", Path(spath).stem)
    for k in ("name", "description", "scenario"):
        v = doc.get(k, name)
        if not isinstance(v, str) or not v.strip():
            raise CampaignError(f"{spath}: {k}: expected a non-empty string, got {_describe(v)}")
    sc_path = Path(doc["scenario"])
    sc_path = sc_path if sc_path.is_absolute() else base_dir / sc_path
    if not sc_path.is_file():
        raise CampaignError(f"{spath}: scenario: base scenario file {str(sc_path)!r} not found")
    scenario = load_scenario(sc_path)  # its own errors name its file and key
    aircraft = load_aircraft(scenario.aircraft)
    duration = None
    if "duration_s" in doc:
        duration = float(_number(doc, "duration_s", spath, "", lo=scenario.dt, hi=1.0e5))
    rotor = doc.get("rotor")
    if rotor is not None and rotor not in ROTORS:
        raise CampaignError(f"{spath}: rotor: {_describe(rotor)} is not one of {', '.join(ROTORS)}")

    tables = {}
    for tname in ("zip", "grid"):
        g = doc.get(tname, {})
        if not isinstance(g, dict):
            raise CampaignError(f"{spath}: {tname}: expected a table [{tname}], got {_describe(g)}")
        _check_keys(g, PARAMETERS, (), spath, f"{tname}.")
        vals_of: dict[str, tuple] = {}
        for k, vals in g.items():
            if k in tables.get("zip", {}):
                raise CampaignError(f"{spath}: {tname}.{k}: {k} is already varied in [zip]")
            if not isinstance(vals, list) or not vals:
                raise CampaignError(f"{spath}: {tname}.{k}: expected a non-empty list of values, got "
                                    f"{_describe(vals)}")
            vals_of[k] = tuple(_value(PARAMETERS[k], x, spath, f"{tname}.{k}[{i}]", aircraft)
                               for i, x in enumerate(vals))
            if tname == "grid" and len(set(vals_of[k])) != len(vals_of[k]):
                raise CampaignError(f"{spath}: grid.{k}: duplicate values")
        tables[tname] = vals_of
    zipped, grid = tables["zip"], tables["grid"]
    if zipped:
        n0, k0 = len(next(iter(zipped.values()))), next(iter(zipped))
        for k, vals in zipped.items():
            if len(vals) != n0:
                raise CampaignError(f"{spath}: zip.{k}: {len(vals)} values, but zip.{k0} has {n0} (the "
                                    "parameters of [zip] vary together: one value each per run)")

    samples, seed, disp = 0, 0, {}
    d = doc.get("dispersions")
    if d is not None:
        if not isinstance(d, dict):
            raise CampaignError(f"{spath}: dispersions: expected a table [dispersions], got {_describe(d)}")
        _check_keys(d, set(PARAMETERS) | {"samples", "seed"}, ("samples", "seed"), spath, "dispersions.")
        samples = int(_number(d, "samples", spath, "dispersions.", lo=1, hi=1_000_000, integer=True))
        seed = int(_number(d, "seed", spath, "dispersions.", lo=0, hi=2**63 - 1, integer=True))
        for k, t in d.items():
            if k in ("samples", "seed"):
                continue
            if k in grid or k in zipped:
                raise CampaignError(f"{spath}: dispersions.{k}: {k} is already varied in "
                                    f"[{'grid' if k in grid else 'zip'}]")
            disp[k] = _distribution(PARAMETERS[k], t, spath, f"dispersions.{k}", aircraft)
        if not disp:
            raise CampaignError(f"{spath}: dispersions: no parameter to disperse (give e.g. "
                                f"mass_kg = {{distribution = \"normal\", mean = ..., sd = ...}})")
    varied = tuple(zipped) + tuple(grid) + tuple(disp)
    if not varied:
        raise CampaignError(f"{spath}: nothing varies: give a [grid], [zip] and/or [dispersions]")
    where = {k: ("zip." if k in zipped else "grid." if k in grid else "dispersions.") + k for k in varied}
    if ("turbulence_seed" in varied and scenario.turbulence is None
            and "turbulence_wind_20ft_kn" not in varied):
        raise CampaignError(f"{spath}: {where['turbulence_seed']}: the base scenario {sc_path.name} has no "
                            "turbulence: set [environment] turbulence = \"dryden\" in it, or vary "
                            "turbulence_wind_20ft_kn too")
    if "input_scale" in varied and not scenario.inputs:
        raise CampaignError(f"{spath}: {where['input_scale']}: the base scenario {sc_path.name} has no "
                            "[[inputs]] to scale")

    o = doc.get("outputs", {})
    if not isinstance(o, dict):
        raise CampaignError(f"{spath}: outputs: expected a table [outputs], got {_describe(o)}")
    _check_keys(o, {"formats", "decimation", "channels"}, (), spath, "outputs.")
    formats = o.get("formats", ["npz"])
    if not isinstance(formats, list) or not formats or any(f not in FORMATS for f in formats):
        raise CampaignError(f"{spath}: outputs.formats: expected a non-empty list of {', '.join(FORMATS)}, "
                            f"got {_describe(formats)}")
    dec = int(_number(o, "decimation", spath, "outputs.", default=scenario.outputs.decimation, lo=1,
                      hi=100000, integer=True))
    ch = o.get("channels", "vehicle")
    names = vehicle_schema().names
    if isinstance(ch, list):
        for i, c in enumerate(ch):
            if c not in names and c not in _CHANNELS_VEHICLE_EXTRA:
                near = closest_key(str(c), names)
                hint = f"; did you mean {near}?" if near else ""
                raise CampaignError(f"{spath}: outputs.channels[{i}]: no channel {_describe(c)}{hint}")
        ch = tuple(ch)
    elif ch not in ("vehicle", "all"):
        raise CampaignError(f"{spath}: outputs.channels: expected \"vehicle\", \"all\" or a list of channel "
                            f"names, got {_describe(ch)}")
    outputs = Outputs(tuple(formats), dec, ch)

    pl = doc.get("plots", {})
    if not isinstance(pl, dict):
        raise CampaignError(f"{spath}: plots: expected a table [plots], got {_describe(pl)}")
    _check_keys(pl, {"channels", "figures"}, (), spath, "plots.")
    plots = Plots()
    pc = pl.get("channels", list(plots.channels))
    pf = pl.get("figures", list(plots.figures))
    for key, vals, known in (("channels", pc, names), ("figures", pf, tuple(FIGURES))):
        if not isinstance(vals, list):
            raise CampaignError(f"{spath}: plots.{key}: expected a list, got {_describe(vals)}")
        for i, c in enumerate(vals):
            if c not in known:
                near = closest_key(str(c), known)
                hint = f"; did you mean {near}?" if near else ""
                raise CampaignError(f"{spath}: plots.{key}[{i}]: unknown {key[:-1]} {_describe(c)}{hint}")
    plots = Plots(tuple(pc), tuple(pf))
    return Campaign(spath, name, doc["description"], scenario, aircraft, duration, rotor, grid, zipped,
                    samples, seed, disp, outputs, plots)


def load_campaign(path: str | Path) -> Campaign:
    """Read and validate a campaign file; errors name the file and the key."""
    path = Path(path)
    return parse_campaign(read_toml(path, "campaign file", error=CampaignError), path)


def campaign_sha256(path: str | Path) -> str:
    """SHA-256 of a campaign file's bytes (recorded in ``campaign.json``)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def campaigns_dir() -> Path:
    """The shipped ``scenarios/campaigns/`` directory."""
    from sim.scenario import scenarios_dir

    return scenarios_dir() / "campaigns"


def shipped_campaigns() -> list[Path]:
    return sorted(campaigns_dir().glob("*.toml"))


def canonical_json(doc) -> str:
    """The canonical JSON text of a key document (sorted keys)."""
    return json.dumps(doc, sort_keys=True)

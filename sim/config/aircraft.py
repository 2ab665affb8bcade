"""The aircraft configuration: one TOML file (units in the key names, a source per table) loaded into a
frozen :class:`AircraftConfig`, every field validated at load.

All stored values are SI with angles in radians; the TOML holds degrees where the key ends in ``_deg``.
Kernels never see this object: each subsystem builds its own NamedTuple of floats and arrays from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.config.schema import ConfigError, parse_table, spec
from sim.config.toml_tables import Table, read_toml

__all__ = [
    "AircraftConfig",
    "Vehicle",
    "MainRotor",
    "ControlRange",
    "Blade",
    "Airfoil",
    "TailRotor",
    "Surface",
    "Fuselage",
    "load_aircraft",
    "default_aircraft_path",
    "ConfigError",
]

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Vehicle:
    """Rigid-body data of the whole helicopter (body axes, origin at the CG).

    ``cg_offset_x`` / ``cg_offset_y`` [m] (optional keys ``cg_offset_x_m``, ``cg_offset_y_m``, default 0):
    the CG forward / to the right of the reference point at which the file gives every position and the
    fuselage loads (the CG of the data, e.g. ``cg_ahead_of_hub``); :func:`sim.airframe.airframe_params`
    measures everything from the moved CG. The inertias are those of the file (about the CG)."""

    source: str
    mass: float = spec("kg", gt=0.0)
    ixx: float = spec("kg_m2", gt=0.0)
    iyy: float = spec("kg_m2", gt=0.0)
    izz: float = spec("kg_m2", gt=0.0)
    ixz: float = spec("kg_m2")
    hub_above_cg: float = spec("m", ge=0.0)
    cg_ahead_of_hub: float = spec("m")
    shaft_tilt_forward: float = spec("deg", ge=-20.0, le=20.0)
    # optional: the centre of gravity moved from the reference point at which every position of the file
    # (hub, tail rotor, tailplane, fin) and the fuselage's loads are given (body axes: forward, right)
    cg_offset_x: float = spec("m", ge=-1.0, le=1.0, default=0.0)
    cg_offset_y: float = spec("m", ge=-1.0, le=1.0, default=0.0)

    def __post_init__(self):
        if self.ixx * self.izz - self.ixz**2 <= 0.0:
            raise ConfigError(
                "ixx_kg_m2 * izz_kg_m2 - ixz_kg_m2^2 must be positive (inertia not positive definite)")


@dataclass(frozen=True)
class ControlRange:
    """Blade-pitch ranges of the main-rotor controls (rad)."""

    source: str
    collective: tuple = spec("deg", kind="floats", length=2, ge=-30.0, le=40.0)
    lateral_cyclic: tuple = spec("deg", kind="floats", length=2, ge=-30.0, le=30.0)
    longitudinal_cyclic: tuple = spec("deg", kind="floats", length=2, ge=-30.0, le=30.0)
    # added by the airframe task (optional key): blade-pitch rate limit of the swashplate actuators
    actuator_rate: float = spec("deg", suffix="_deg_s", gt=0.0, le=2000.0, default=math.radians(60.0))

    def __post_init__(self):
        for name in ("collective", "lateral_cyclic", "longitudinal_cyclic"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ConfigError(
                    f"{name}_deg: lower limit {math.degrees(lo):g} must be below {math.degrees(hi):g}")


@dataclass(frozen=True)
class MainRotor:
    """Main-rotor geometry and operating speed."""

    source: str
    control_range: ControlRange
    blades: int = spec("-", kind="int", ge=2, le=8)
    radius: float = spec("m", gt=0.0)
    omega: float = spec("rad_s", gt=0.0)
    chord: float = spec("m", gt=0.0)
    twist: float = spec("deg", ge=-30.0, le=30.0)
    root_cutout: float = spec("r_over_R", suffix="_r_over_R", ge=0.0, lt=1.0)
    lift_slope: float = spec("per_rad", gt=0.0)
    profile_drag: float = spec("-", ge=0.0)
    flap_inertia: float = spec("kg_m2", gt=0.0)
    flap_spring: float = spec("N_m_per_rad", ge=0.0)
    induced_power_factor: float = spec("-", ge=1.0, le=1.5, default=1.0)

    @property
    def solidity(self) -> float:
        """Rotor solidity N_b c / (pi R)."""
        return self.blades * self.chord / (math.pi * self.radius)

    @property
    def tip_speed(self) -> float:
        """Omega R [m/s]."""
        return self.omega * self.radius


@dataclass(frozen=True)
class Blade:
    """Elastic blade properties. Distributed values are numbers (uniform) or lists over the stations.

    Stiffnesses are non-dimensional with m0 Omega^2 R^4 (m0 = mass per length at the first station),
    as published; use :meth:`distribution` for dimensional SI values at any radius.
    """

    source: str
    stations: tuple = spec("r_over_R", suffix="_r_over_R", kind="floats", ge=0.0, le=1.0)
    mass_per_length: object = spec("kg_m", kind="float_or_floats", gt=0.0)
    flap_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0)
    lag_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0)
    torsion_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0)
    mass_radius_of_gyration: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0,
                                           lt=0.5)
    km1: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0, lt=0.5)
    km2: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0, lt=0.5)
    clamp_offset: float = spec("r_over_R", suffix="_r_over_R", ge=0.0, lt=0.5)
    lock_number: float = spec("-", gt=0.0)
    structural_damping_ratio: float = spec("-", ge=0.0, lt=1.0)

    def __post_init__(self):
        st = self.stations
        if len(st) < 2 or any(b <= a for a, b in zip(st, st[1:], strict=False)):
            raise ConfigError("stations_r_over_R: need at least 2 strictly increasing stations")
        for name in ("mass_per_length", "flap_stiffness", "lag_stiffness", "torsion_stiffness",
                     "mass_radius_of_gyration", "km1", "km2"):
            v = getattr(self, name)
            if isinstance(v, tuple) and len(v) != len(st):
                raise ConfigError(f"{name}: {len(v)} values for {len(st)} stations_r_over_R")

    def distribution(self, name: str, r_over_R) -> np.ndarray:
        """Property ``name`` at radii ``r_over_R`` (linear interpolation between stations), as stored
        (kg/m, non-dimensional stiffness, or r/R for radii of gyration)."""
        v = getattr(self, name)
        r = np.asarray(r_over_R, dtype=float)
        if not isinstance(v, tuple):
            return np.full_like(r, float(v))
        return np.interp(r, np.asarray(self.stations), np.asarray(v, dtype=float))

    @property
    def is_uniform(self) -> bool:
        return not any(isinstance(getattr(self, n), tuple) for n in (
            "mass_per_length", "flap_stiffness", "lag_stiffness", "torsion_stiffness",
            "mass_radius_of_gyration", "km1", "km2"))


@dataclass(frozen=True)
class Airfoil:
    """Parameters of the main-rotor section (NACA 23012) from which the +-180 deg tables are built."""

    source: str
    name: str = spec("-", kind="str")
    lift_slope: float = spec("per_rad", gt=0.0, le=7.5)
    zero_lift_angle: float = spec("deg", ge=-10.0, le=10.0)
    cd_min: float = spec("-", gt=0.0, lt=0.1)
    cl_max: float = spec("-", gt=0.0, lt=3.0)
    stall_angle: float = spec("deg", gt=0.0, lt=40.0)
    cm_quarter_chord: float = spec("-", ge=-0.2, le=0.2)
    drag_divergence_mach: float = spec("-", gt=0.3, lt=1.0)


@dataclass(frozen=True)
class TailRotor:
    """Tail-rotor data; position from the CG in body axes."""

    source: str
    blades: int = spec("-", kind="int", ge=2, le=8)
    radius: float = spec("m", gt=0.0)
    chord: float = spec("m", gt=0.0)
    omega: float = spec("rad_s", gt=0.0)
    twist: float = spec("deg", ge=-30.0, le=30.0)
    lift_slope: float = spec("per_rad", gt=0.0)
    profile_drag: float = spec("-", ge=0.0)
    x: float = spec("m")
    z: float = spec("m")
    # added by the airframe task (optional keys): pedal -> tail-rotor collective range and rate limit
    collective_range: tuple = spec("deg", kind="floats", length=2, ge=-40.0, le=40.0,
                                   default=[math.radians(-8.0), math.radians(20.0)])
    collective_rate: float = spec("deg", suffix="_deg_s", gt=0.0, le=2000.0, default=math.radians(60.0))
    induced_power_factor: float = spec("-", ge=1.0, le=1.5, default=1.0)

    def __post_init__(self):
        lo, hi = self.collective_range
        if not lo < hi:
            raise ConfigError(f"collective_range_deg: lower limit {math.degrees(lo):g} must be below "
                              f"{math.degrees(hi):g}")

    @property
    def solidity(self) -> float:
        return self.blades * self.chord / (math.pi * self.radius)


@dataclass(frozen=True)
class Surface:
    """A lifting surface of the empennage (tailplane or fin); position from the CG in body axes."""

    source: str
    area: float = spec("m2", gt=0.0)
    incidence: float = spec("deg", ge=-30.0, le=30.0)
    lift_slope: float = spec("per_rad", gt=0.0)
    cl_max: float = spec("-", gt=0.0)
    x: float = spec("m")
    z: float = spec("m")
    # added by the airframe task (optional key): zero-lift drag coefficient on the surface area
    profile_drag: float = spec("-", ge=0.0, lt=1.0, default=0.01)


@dataclass(frozen=True)
class Fuselage:
    """Padfield's fuselage polynomials (dimensional at the reference speed; alpha, beta in rad)."""

    source: str
    reference_speed: float = spec("m_s", gt=0.0)
    polynomial_limit: float = spec("deg", gt=0.0, le=45.0)
    x_coeffs: tuple = spec("N", kind="floats", length=4)
    z_coeffs: tuple = spec("N", kind="floats", length=4)
    m_coeffs: tuple = spec("N_m", kind="floats", length=4)
    y_coeffs: tuple = spec("N", kind="floats", length=4)
    n_coeffs: tuple = spec("N_m", kind="floats", length=4)
    reference_length: float = spec("m", gt=0.0)
    plan_area: float = spec("m2", gt=0.0)
    side_area: float = spec("m2", gt=0.0)


@dataclass(frozen=True)
class AircraftConfig:
    """The whole aircraft, as loaded from one TOML file (see ``sim/config/bo105.toml``)."""

    name: str
    path: str
    vehicle: Vehicle
    main_rotor: MainRotor
    blade: Blade
    airfoil: Airfoil
    tail_rotor: TailRotor
    tailplane: Surface
    fin: Surface
    fuselage: Fuselage


_SECTIONS = {
    "vehicle": Vehicle,
    "main_rotor": MainRotor,
    "blade": Blade,
    "airfoil": Airfoil,
    "tail_rotor": TailRotor,
    "tailplane": Surface,
    "fin": Surface,
    "fuselage": Fuselage,
}


def default_aircraft_path() -> Path:
    """Path of the shipped Bo-105 configuration."""
    return Path(__file__).with_name("bo105.toml")


def load_aircraft(path: str | Path | None = None) -> AircraftConfig:
    """Load and validate an aircraft TOML file (default: the shipped Bo-105).

    Raises
    ------
    ConfigError
        For a missing, unknown, mistyped or non-physical value, naming the file and the key.
    """
    path = Path(path) if path is not None else default_aircraft_path()
    data = read_toml(path, "aircraft file", missing=ConfigError)
    top = Table(data, path)
    top.check_keys(("schema_version", "name", *_SECTIONS))
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ConfigError(
            f"{path}: schema_version = {version!r}, this helisim reads version {SCHEMA_VERSION}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{path}: missing key name (the aircraft name)")
    sections = {key: parse_table(cls, top.table(key, required=True), path, key)
                for key, cls in _SECTIONS.items()}
    return AircraftConfig(name=name, path=str(path), **sections)

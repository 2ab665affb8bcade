"""The aircraft configuration: one TOML file (units in the key names, a source per table) loaded into a
frozen :class:`AircraftConfig`, every field validated at load.

All stored values are SI with angles in radians; the TOML holds degrees where the key ends in ``_deg``.
Kernels never see this object: each subsystem builds its own NamedTuple of floats and arrays from it.
"""

from __future__ import annotations

import dataclasses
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
    "Hinges",
    "RotorPlacement",
    "MainRotorEntry",
    "Mixing",
    "INCEPTORS",
    "ROTATIONS",
    "load_aircraft",
    "aircraft_path",
    "shipped_aircraft",
    "single_rotor_mixing",
    "default_aircraft_path",
    "ConfigError",
]

SCHEMA_VERSION = 1


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """Rigid-body data of the whole helicopter (body axes, origin at the CG).

    Products of inertia in Padfield's convention (the inertia matrix is ``[[ixx, -ixy, -ixz], [-ixy, iyy,
    -iyz], [-ixz, -iyz, izz]]``). The hub keys (``hub_above_cg_m``, ``cg_ahead_of_hub_m``,
    ``shaft_tilt_forward_deg``) belong to the single-rotor layout; with ``[[main_rotors]]`` every rotor
    gives its own position and shaft.

    ``cg_offset_x`` / ``cg_offset_y`` [m] (optional keys ``cg_offset_x_m``, ``cg_offset_y_m``, default 0):
    the CG forward / to the right of the reference point at which the file gives every position and the
    fuselage loads (the CG of the data, e.g. ``cg_ahead_of_hub``, or the rotors' ``position_m``);
    :func:`sim.airframe.airframe_params` measures everything from the moved CG. The inertias are those of
    the file (about the CG)."""

    source: str
    mass: float = spec("kg", gt=0.0)
    ixx: float = spec("kg_m2", gt=0.0)
    iyy: float = spec("kg_m2", gt=0.0)
    izz: float = spec("kg_m2", gt=0.0)
    ixz: float = spec("kg_m2")
    ixy: float = spec("kg_m2", default=0.0)
    iyz: float = spec("kg_m2", default=0.0)
    hub_above_cg: float | None = spec("m", ge=0.0, default=None)
    cg_ahead_of_hub: float | None = spec("m", default=None)
    shaft_tilt_forward: float | None = spec("deg", ge=-20.0, le=20.0, default=None)
    # optional: the centre of gravity moved from the reference point at which every position of the file
    # (hub, tail rotor, tailplane, fin) and the fuselage's loads are given (body axes: forward, right)
    cg_offset_x: float = spec("m", ge=-1.0, le=1.0, default=0.0)
    cg_offset_y: float = spec("m", ge=-1.0, le=1.0, default=0.0)
    # drive train (optional): engine power = rotor shaft powers / transmission_efficiency + accessory_power
    transmission_efficiency: float = spec("-", gt=0.5, le=1.0, default=1.0)
    accessory_power: float = spec("W", ge=0.0, default=0.0)

    def __post_init__(self):
        if self.ixx * self.izz - self.ixz**2 <= 0.0:
            raise ConfigError(
                "ixx_kg_m2 * izz_kg_m2 - ixz_kg_m2^2 must be positive (inertia not positive definite)")
        if np.any(np.linalg.eigvalsh(self.inertia) <= 0.0):
            raise ConfigError(
                f"the inertia matrix of ixx_kg_m2 = {self.ixx:g}, iyy_kg_m2 = {self.iyy:g}, izz_kg_m2 = "
                f"{self.izz:g}, ixy_kg_m2 = {self.ixy:g}, ixz_kg_m2 = {self.ixz:g}, iyz_kg_m2 = {self.iyz:g} "
                f"is not positive definite")

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia matrix about the CG, body axes [kg m^2]."""
        return np.array([[self.ixx, -self.ixy, -self.ixz], [-self.ixy, self.iyy, -self.iyz],
                         [-self.ixz, -self.iyz, self.izz]])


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
    # wake-curvature factor K_R of the full model's inflow (sim.rotor.aeroelastic.inflow), used only when
    # the rotor option wake_curvature is on
    wake_curvature_factor: float = spec("-", ge=0.0, le=5.0, default=0.0)

    @property
    def solidity(self) -> float:
        """Rotor solidity N_b c / (pi R)."""
        return self.blades * self.chord / (math.pi * self.radius)

    @property
    def tip_speed(self) -> float:
        """Omega R [m/s]."""
        return self.omega * self.radius


@dataclass(frozen=True, kw_only=True)
class Blade:
    """Elastic blade properties. Distributed values are numbers (uniform) or lists over the stations.

    Stiffnesses are non-dimensional with m0 Omega^2 R^4 (m0 = mass per length at the first station),
    as published; use :meth:`distribution` for dimensional SI values at any radius. A blade that is rigid
    outboard of its hinges (``[hinges] outboard = "rigid"``) needs no stiffnesses; an articulated blade
    starts at its inboard hinge and takes no ``clamp_offset_r_over_R``.
    """

    source: str
    stations: tuple = spec("r_over_R", suffix="_r_over_R", kind="floats", ge=0.0, le=1.0)
    mass_per_length: object = spec("kg_m", kind="float_or_floats", gt=0.0)
    flap_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0, default=None)
    lag_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0, default=None)
    torsion_stiffness: object = spec("nd", kind="float_or_floats", gt=0.0, default=None)
    mass_radius_of_gyration: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0,
                                           lt=0.5)
    km1: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0, lt=0.5)
    km2: object = spec("r_over_R", suffix="_r_over_R", kind="float_or_floats", ge=0.0, lt=0.5)
    clamp_offset: float | None = spec("r_over_R", suffix="_r_over_R", ge=0.0, lt=0.5, default=None)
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

    @property
    def has_stiffness(self) -> bool:
        """True when the bending and torsion stiffnesses are given (an elastic blade)."""
        return None not in (self.flap_stiffness, self.lag_stiffness, self.torsion_stiffness)

    def distribution(self, name: str, r_over_R) -> np.ndarray:
        """Property ``name`` at radii ``r_over_R`` (linear interpolation between stations), as stored
        (kg/m, non-dimensional stiffness, or r/R for radii of gyration)."""
        v = getattr(self, name)
        if v is None:
            raise ConfigError(f"blade property {name} is not given (a blade rigid outboard of its hinges)")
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
    # drag area of the rotor hub and mast (optional), acting at the hub (sim.core.fuselage.hub_drag_add)
    hub_drag_area: float = spec("m2", ge=0.0, default=0.0)


@dataclass(frozen=True, kw_only=True)
class Hinges:
    """Flap and lag hinges of an articulated blade (``[hinges]`` of a rotor design).

    Offsets are radii from the rotor centre [m]; the blade's structure starts at the inboard hinge. Springs
    [N m/rad] and dampers [N m s/rad] act on the hinge rotation (flap up, lag back); ``outboard`` says
    whether the blade outboard of the hinges is ``"elastic"`` (the rotating-beam FEM) or ``"rigid"`` (its
    only degrees of freedom are the two hinge rotations). The pitch bearing is outboard of both hinges and
    there is no pitch-flap or pitch-lag coupling.
    """

    source: str
    flap_hinge_offset: float = spec("m", ge=0.0)
    lag_hinge_offset: float = spec("m", ge=0.0)
    flap_spring: float = spec("N_m_per_rad", ge=0.0, default=0.0)
    lag_spring: float = spec("N_m_per_rad", ge=0.0, default=0.0)
    flap_damper: float = spec("N_m_s_per_rad", ge=0.0, default=0.0)
    lag_damper: float = spec("N_m_s_per_rad", ge=0.0, default=0.0)
    outboard: str = spec("-", kind="str", default="elastic")

    def __post_init__(self):
        if self.outboard not in ("elastic", "rigid"):
            raise ConfigError(f"outboard = {self.outboard!r}: must be \"elastic\" or \"rigid\"")

    @property
    def rigid(self) -> bool:
        return self.outboard == "rigid"

    @property
    def root(self) -> float:
        """Radius of the inboard hinge, where the blade's structure starts [m]."""
        return min(self.flap_hinge_offset, self.lag_hinge_offset)


ROTATIONS = {"anticlockwise": 1, "clockwise": -1}
"""Sense of rotation seen from above -> sign (+1 anticlockwise, the reference rotor of the full model)."""
ROTOR_MODELS = ("rom", "full")


@dataclass(frozen=True, kw_only=True)
class RotorPlacement:
    """One ``[[main_rotors]]`` entry: where a rotor of a given design sits and how it turns.

    ``position`` is the hub centre from the CG in body axes [m]; the shaft is tilted forward by
    ``shaft_tilt_forward`` and then to starboard by ``shaft_tilt_right`` (rad; both tilt the thrust
    that way); ``rotation`` is the sense seen from above; ``model`` the rotor model flown by default
    (``"rom"`` with ``database``, a path relative to the aircraft file, or ``"full"``).
    """

    source: str
    name: str = spec("-", kind="str")
    design: str = spec("-", kind="str")
    position: tuple = spec("m", kind="floats", length=3)
    shaft_tilt_forward: float = spec("deg", ge=-30.0, le=30.0, default=0.0)
    shaft_tilt_right: float = spec("deg", ge=-30.0, le=30.0, default=0.0)
    rotation: str = spec("-", kind="str")
    model: str = spec("-", kind="str", default="rom")
    database: str | None = spec("-", kind="str", default=None)

    def __post_init__(self):
        if self.rotation not in ROTATIONS:
            raise ConfigError(f"rotation = {self.rotation!r}: must be \"anticlockwise\" or \"clockwise\" "
                              f"(seen from above)")
        if self.model not in ROTOR_MODELS:
            raise ConfigError(f"model = {self.model!r}: must be one of {', '.join(ROTOR_MODELS)}")
        if not all(c.isalnum() or c == "_" for c in self.name):
            raise ConfigError(f"name = {self.name!r}: use letters, digits and _ only")


@dataclass(frozen=True)
class MainRotorEntry:
    """A main rotor of the aircraft: its placement and its design (rotor, blade, airfoil, hinges)."""

    placement: RotorPlacement
    main_rotor: MainRotor
    blade: Blade
    airfoil: Airfoil
    hinges: Hinges | None = None

    @property
    def name(self) -> str:
        return self.placement.name

    @property
    def position(self) -> np.ndarray:
        """(3,) hub centre from the CG, body axes [m]."""
        return np.array(self.placement.position, dtype=float)

    @property
    def sense(self) -> int:
        """+1 anticlockwise seen from above (the full model's reference rotor), -1 clockwise."""
        return ROTATIONS[self.placement.rotation]

    @property
    def body_to_shaft(self) -> np.ndarray:
        """(3, 3) ``S`` with ``v_shaft = S v_body``: the forward tilt, then the tilt to starboard."""
        from sim.conventions import body_to_shaft_dcm

        S = body_to_shaft_dcm(self.placement.shaft_tilt_forward)
        a = self.placement.shaft_tilt_right
        if a == 0.0:
            return S
        c, s = math.cos(a), math.sin(a)
        return np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]) @ S


INCEPTORS = ("stick_lat", "stick_lon", "collective", "pedal")
"""The four pilot inceptors (normalised, see ``sim/core/actuators.py``) that the mixing maps."""
ROTOR_PITCHES = ("theta0", "theta1s", "theta1c")
TAIL_PITCH = "tail.theta0"


@dataclass(frozen=True, kw_only=True)
class Mixing:
    """Control mixing from the four inceptors to every rotor's blade pitches.

    ``pitch = offset + matrix @ (stick_lat, stick_lon, collective, pedal)`` [rad], one row per entry of
    ``pitches`` (``"ROTOR.theta0"``, ``"ROTOR.theta1s"``, ``"ROTOR.theta1c"`` for every main rotor, and
    ``"tail.theta0"`` with a tail rotor). Cyclic pitches are in each rotor's own azimuth (from the tail,
    in its direction of rotation): the same command on a mirror-image rotor gives the mirror-image
    response. TOML keys ``offset_deg`` (n,) and ``matrix_deg`` (n rows of 4).
    """

    source: str
    pitches: tuple
    offset: tuple
    matrix: tuple

    @property
    def offset_array(self) -> np.ndarray:
        return np.array(self.offset, dtype=float)

    @property
    def matrix_array(self) -> np.ndarray:
        return np.array(self.matrix, dtype=float).reshape(len(self.pitches), len(INCEPTORS))

    def row(self, pitch: str) -> int:
        """Row index of ``pitch`` (e.g. ``"left.theta0"``)."""
        return self.pitches.index(pitch)


@dataclass(frozen=True)
class AircraftConfig:
    """The whole aircraft, as loaded from one TOML file (``sim/config/bo105.toml``,
    ``sim/config/side_by_side.toml``; the layouts are described in ``docs/aircraft.md``).

    ``rotors`` holds every main rotor (:class:`MainRotorEntry`); ``main_rotor``, ``blade``, ``airfoil`` and
    ``hinges`` are those of the first one (the whole story for a single-rotor aircraft; use
    :meth:`for_rotor` for the others). ``tail_rotor``, ``tailplane`` and ``fin`` are None when the aircraft
    has none.
    """

    name: str
    path: str
    vehicle: Vehicle
    main_rotor: MainRotor
    blade: Blade
    airfoil: Airfoil
    tail_rotor: TailRotor | None
    tailplane: Surface | None
    fin: Surface | None
    fuselage: Fuselage
    hinges: Hinges | None = None
    rotors: tuple = ()
    mixing: Mixing | None = None

    @property
    def n_rotors(self) -> int:
        return len(self.rotors)

    @property
    def rotor_names(self) -> tuple:
        return tuple(e.name for e in self.rotors)

    def for_rotor(self, i: int) -> AircraftConfig:
        """This configuration seen from main rotor ``i`` (its design as ``main_rotor``, ``blade``,
        ``airfoil``, ``hinges``): what the rotor models (full model, ROM, database build) take."""
        e = self.rotors[i]
        if (e.main_rotor, e.blade, e.airfoil, e.hinges) == (self.main_rotor, self.blade, self.airfoil,
                                                           self.hinges):
            return self
        return dataclasses.replace(self, main_rotor=e.main_rotor, blade=e.blade, airfoil=e.airfoil,
                                   hinges=e.hinges)

    @property
    def blade_root(self) -> float:
        """Radius where the (first) main rotor's blade structure starts, r/R: the clamp of a hingeless
        blade, the inboard hinge of an articulated one."""
        if self.hinges is not None:
            return self.hinges.root / self.main_rotor.radius
        return self.blade.clamp_offset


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
_OPTIONAL_SINGLE = {"hinges": Hinges, "mixing": None}
_DESIGN_SECTIONS = {"main_rotor": MainRotor, "blade": Blade, "airfoil": Airfoil}
_MULTI_REQUIRED = ("vehicle", "designs", "main_rotors", "mixing", "fuselage")
_MULTI_OPTIONAL = {"tail_rotor": TailRotor, "tailplane": Surface, "fin": Surface}
_HUB_KEYS = ("hub_above_cg", "cg_ahead_of_hub", "shaft_tilt_forward")
_HUB_TOML = {"hub_above_cg": "hub_above_cg_m", "cg_ahead_of_hub": "cg_ahead_of_hub_m",
             "shaft_tilt_forward": "shaft_tilt_forward_deg"}


def is_multi_rotor(cfg) -> bool:
    """True for the layout with ``[[main_rotors]]`` (any number of rotors, each at its own hub, and no
    single ``vehicle.hub_above_cg``): the airframe then takes the main rotors' loads summed in body axes
    at the CG (``sim.airframe.airframe_params``, ``sim.vehicle``)."""
    return cfg.vehicle.hub_above_cg is None


def default_aircraft_path() -> Path:
    """Path of the shipped Bo-105 configuration."""
    return Path(__file__).with_name("bo105.toml")


def shipped_aircraft() -> dict[str, Path]:
    """The aircraft shipped with helisim: name (``bo105``, ``side_by_side``) -> file."""
    return {p.stem: p for p in sorted(Path(__file__).parent.glob("*.toml"))}


def aircraft_path(aircraft: str | Path | None) -> Path:
    """The file of ``aircraft``: a shipped name (``bo105``, ``side_by_side``), a path to a TOML file, or
    None for the default (the Bo-105). Raises :class:`ConfigError` for an unknown name."""
    if aircraft is None:
        return default_aircraft_path()
    p = Path(aircraft)
    if p.suffix == ".toml" or p.exists() or len(p.parts) > 1:
        return p
    shipped = shipped_aircraft()
    if str(aircraft) in shipped:
        return shipped[str(aircraft)]
    raise ConfigError(f"unknown aircraft {str(aircraft)!r}: give a TOML file or one of the shipped aircraft "
                      f"({', '.join(shipped)})")


def load_aircraft(path: str | Path | None = None) -> AircraftConfig:
    """Load and validate an aircraft TOML file, or a shipped aircraft by name (default: the Bo-105).

    Two layouts (``docs/aircraft.md``): the single-rotor layout (``[main_rotor]``, ``[blade]``,
    ``[airfoil]`` and the hub position in ``[vehicle]``, as ``bo105.toml``) and the layout with any number
    of main rotors (``[designs.NAME.*]`` and ``[[main_rotors]]``, as ``side_by_side.toml``).

    Raises
    ------
    ConfigError
        For a missing, unknown, mistyped or non-physical value, naming the file and the key.
    """
    path = aircraft_path(path)
    data = read_toml(path, "aircraft file", missing=ConfigError)
    top = Table(data, path)
    multi = "main_rotors" in data
    top.check_keys(("schema_version", "name", *(
        (*_MULTI_REQUIRED, *_MULTI_OPTIONAL) if multi else (*_SECTIONS, *_OPTIONAL_SINGLE))))
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise ConfigError(
            f"{path}: schema_version = {version!r}, this helisim reads version {SCHEMA_VERSION}")
    name = data.get("name")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{path}: missing key name (the aircraft name)")
    if multi:
        return _load_multi(top, path, name)
    return _load_single(top, path, name)


def _load_single(top: Table, path: Path, name: str) -> AircraftConfig:
    sections = {key: parse_table(cls, top.table(key, required=True), path, key)
                for key, cls in _SECTIONS.items()}
    v = sections["vehicle"]
    for f in _HUB_KEYS:
        if getattr(v, f) is None:
            raise ConfigError(f"{path}: missing key vehicle.{_HUB_TOML[f]} (the single-rotor layout gives "
                              f"the hub position and shaft tilt in [vehicle])")
    ht = top.table("hinges")
    hinges = parse_table(Hinges, ht, path, "hinges") if ht is not None else None
    mr, blade = sections["main_rotor"], sections["blade"]
    _check_design(path, "", mr, blade, hinges)
    placement = RotorPlacement(
        source=sections["vehicle"].source, name="main", design="main",
        position=(-v.cg_ahead_of_hub, 0.0, -v.hub_above_cg), shaft_tilt_forward=v.shaft_tilt_forward,
        shaft_tilt_right=0.0, rotation="anticlockwise", model="rom", database=None)
    entry = MainRotorEntry(placement, mr, blade, sections["airfoil"], hinges)
    mt = top.table("mixing")
    if mt is not None:
        mixing = _parse_mixing(mt, path, (entry,), True)
    else:
        mixing = single_rotor_mixing(mr, sections["tail_rotor"])
    return AircraftConfig(name=name, path=str(path), hinges=hinges, rotors=(entry,), mixing=mixing,
                          **sections)


def _check_design(path, prefix: str, mr: MainRotor, blade: Blade, hinges: Hinges | None) -> None:
    """Checks across the tables of one rotor design (``prefix`` is the dotted TOML prefix)."""
    R = mr.radius
    if hinges is None:
        if blade.clamp_offset is None:
            raise ConfigError(f"{path}: missing key {prefix}blade.clamp_offset_r_over_R (a hingeless blade "
                              f"is clamped there; an articulated one needs a [{prefix}hinges] table)")
        if not blade.has_stiffness:
            raise ConfigError(f"{path}: missing key(s) {prefix}blade.flap_stiffness_nd, lag_stiffness_nd, "
                              f"torsion_stiffness_nd (only a blade rigid outboard of its hinges may omit "
                              f"them)")
        root = blade.clamp_offset
    else:
        if blade.clamp_offset is not None:
            raise ConfigError(f"{path}: {prefix}blade.clamp_offset_r_over_R = {blade.clamp_offset:g} with "
                              f"[{prefix}hinges]: an articulated blade starts at its inboard hinge; remove "
                              f"it")
        if not hinges.rigid and not blade.has_stiffness:
            raise ConfigError(f"{path}: {prefix}hinges.outboard = \"elastic\" needs {prefix}blade."
                              f"flap_stiffness_nd, lag_stiffness_nd and torsion_stiffness_nd")
        for key in ("flap_hinge_offset", "lag_hinge_offset"):
            e = getattr(hinges, key)
            if not e < 0.5 * R:
                raise ConfigError(f"{path}: {prefix}hinges.{key}_m = {e:g} must lie inboard of half the "
                                  f"radius ({0.5 * R:g} m)")
        if not hinges.root < mr.root_cutout * R:
            raise ConfigError(f"{path}: the inboard hinge ({prefix}hinges, {hinges.root:g} m) must lie "
                              f"inboard of the root cut-out ({prefix}main_rotor.root_cutout_r_over_R x R = "
                              f"{mr.root_cutout * R:g} m)")
        root = hinges.root / R
    if blade.stations[0] > root + 1e-12 or blade.stations[-1] < 1.0 - 1e-12:
        raise ConfigError(f"{path}: {prefix}blade.stations_r_over_R = {list(blade.stations)} must cover the "
                          f"blade from its root ({root:g} R) to the tip (1.0)")


def single_rotor_mixing(mr: MainRotor, tr: TailRotor | None) -> Mixing:
    """The mixing of the single-rotor layout without a ``[mixing]`` table: each inceptor moves one pitch
    linearly from end stop to end stop through the control ranges (``sim/core/actuators.py``)."""
    cr = mr.control_range
    rows = [("main.theta0", cr.collective, (0.0, 0.0, 1.0, 0.0), False),
            ("main.theta1s", cr.longitudinal_cyclic, (0.0, -1.0, 0.0, 0.0), True),
            ("main.theta1c", cr.lateral_cyclic, (-1.0, 0.0, 0.0, 0.0), True)]
    if tr is not None:
        rows.append((TAIL_PITCH, tr.collective_range, (0.0, 0.0, 0.0, -1.0), True))
    pitches, offset, matrix = [], [], []
    for pitch, (lo, hi), sel, centred in rows:
        span = hi - lo
        pitches.append(pitch)
        offset.append(lo + 0.5 * span if centred else lo)
        matrix.append(tuple((0.5 * span if centred else span) * k for k in sel))
    return Mixing(source="derived: linear from end stop to end stop through the control ranges",
                  pitches=tuple(pitches), offset=tuple(offset), matrix=tuple(matrix))


def _parse_mixing(tb: Table, path: Path, rotors, has_tail: bool) -> Mixing:
    keys = ("source", "pitches", "offset_deg", "matrix_deg")
    tb.check_keys(keys, required=keys)
    pitches = tb.get("pitches")
    want = [f"{e.name}.{p}" for e in rotors for p in ROTOR_PITCHES] + ([TAIL_PITCH] if has_tail else [])
    if not isinstance(pitches, list) or not all(isinstance(p, str) for p in pitches):
        raise ConfigError(f"{path}: mixing.pitches = {pitches!r}: expected a list of names such as "
                          f"{want[0]!r}")
    bad = [p for p in pitches if p not in want]
    dup = sorted({p for p in pitches if pitches.count(p) > 1})
    missing = [p for p in want if p not in pitches]
    if bad or dup or missing:
        what = "; ".join(x for x in (
            f"unknown {bad}" if bad else "", f"repeated {dup}" if dup else "",
            f"missing {missing}" if missing else "") if x)
        raise ConfigError(f"{path}: mixing.pitches = {pitches!r}: {what} (need each of {want} once)")
    n = len(pitches)
    off = tb.get("offset_deg")
    if not isinstance(off, list) or len(off) != n:
        raise ConfigError(f"{path}: mixing.offset_deg = {off!r}: expected {n} values, one per pitch "
                          f"of mixing.pitches")
    mat = tb.get("matrix_deg")
    if (not isinstance(mat, list) or len(mat) != n
            or not all(isinstance(r, list) and len(r) == len(INCEPTORS) for r in mat)):
        shape = (f"{len(mat)} rows of lengths {[len(r) if isinstance(r, list) else '-' for r in mat]}"
                 if isinstance(mat, list) else type(mat).__name__)
        raise ConfigError(f"{path}: mixing.matrix_deg = {mat!r}: wrong shape ({shape}); expected {n} rows "
                          f"(one per pitch of mixing.pitches) of {len(INCEPTORS)} values "
                          f"({', '.join(INCEPTORS)})")

    def num(v, where):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise ConfigError(f"{path}: {where} = {v!r}: expected a finite number [deg]")
        return math.radians(float(v))

    offset = tuple(num(v, f"mixing.offset_deg[{i}]") for i, v in enumerate(off))
    matrix = tuple(tuple(num(v, f"mixing.matrix_deg[{i}][{j}]") for j, v in enumerate(r))
                   for i, r in enumerate(mat))
    source = str(tb.get("source"))
    tb.finish()
    return Mixing(source=source, pitches=tuple(pitches), offset=offset, matrix=matrix)


def _load_multi(top: Table, path: Path, name: str) -> AircraftConfig:
    for key in _MULTI_REQUIRED:
        if not top.has(key):
            raise ConfigError(f"{path}: missing table [{key}] (layout with [[main_rotors]])")
    vehicle = parse_table(Vehicle, top.table("vehicle", required=True), path, "vehicle")
    for f in _HUB_KEYS:
        if getattr(vehicle, f) is not None:
            raise ConfigError(f"{path}: vehicle.{_HUB_TOML[f]}: with [[main_rotors]] each rotor gives its "
                              f"own position_m and shaft tilt; remove it from [vehicle]")
    designs_t = top.table("designs", required=True)
    if not designs_t.t:
        raise ConfigError(f"{path}: [designs] must hold at least one rotor design ([designs.NAME.main_rotor] "
                          f"...)")
    designs = {}
    for dname in list(designs_t.t):
        dt = designs_t.table(dname, required=True)
        dt.check_keys((*_DESIGN_SECTIONS, "hinges"), required=tuple(_DESIGN_SECTIONS))
        parts = {key: parse_table(cls, dt.table(key, required=True), path, dt.key(key))
                 for key, cls in _DESIGN_SECTIONS.items()}
        ht = dt.table("hinges")
        hinges = parse_table(Hinges, ht, path, dt.key("hinges")) if ht is not None else None
        dt.finish()
        _check_design(path, dt.prefix + ".", parts["main_rotor"], parts["blade"], hinges)
        designs[dname] = (parts["main_rotor"], parts["blade"], parts["airfoil"], hinges)
    designs_t.finish()
    entries_t = top.array_of_tables("main_rotors")
    if not entries_t:
        raise ConfigError(f"{path}: [[main_rotors]] must be an array of tables with at least one rotor")
    entries = []
    for i, et in enumerate(entries_t):
        pl = parse_table(RotorPlacement, et, path, et.prefix)
        if pl.design not in designs:
            raise ConfigError(f"{path}: main_rotors[{i}].design = {pl.design!r}: no [designs.{pl.design}] "
                              f"(designs: {', '.join(designs)})")
        if pl.name in [e.name for e in entries] or pl.name == "tail":
            raise ConfigError(f"{path}: main_rotors[{i}].name = {pl.name!r}: names must be unique and not "
                              f"\"tail\"")
        if pl.database is not None:
            db = Path(pl.database)
            if not db.is_absolute():
                db = (path.parent / db).resolve()
            pl = dataclasses.replace(pl, database=str(db))
        entries.append(MainRotorEntry(pl, *designs[pl.design]))
    opt = {}
    for k, cls in _MULTI_OPTIONAL.items():
        t = top.table(k)
        opt[k] = parse_table(cls, t, path, k) if t is not None else None
    mixing = _parse_mixing(top.table("mixing", required=True), path, entries, opt["tail_rotor"] is not None)
    fuselage = parse_table(Fuselage, top.table("fuselage", required=True), path, "fuselage")
    first = entries[0]
    return AircraftConfig(
        name=name, path=str(path), vehicle=vehicle, main_rotor=first.main_rotor, blade=first.blade,
        airfoil=first.airfoil, tail_rotor=opt["tail_rotor"], tailplane=opt["tailplane"], fin=opt["fin"],
        fuselage=fuselage, hinges=first.hinges, rotors=tuple(entries), mixing=mixing)

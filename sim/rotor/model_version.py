"""The full aeroelastic model's version: a key from what its code computes, and a numerical fingerprint.

A rotor database is only valid for the full model that built it. Two checks say which model that is:

**The version key** (:func:`model_version`, ``aeroelastic-ast-<16 hex>``): SHA-256 over the normalised
syntax tree of every module the physics of the full model is written in (:data:`MODEL_SOURCES`: the
model itself, ``sim/rotor/aeroelastic/*.py``, the rotor contract and the conventions it uses) and the
numerical configuration of the compiled kernels (``rotor_db.jit.NUMBA_OPTIONS``: ``fastmath`` and
``error_model``). Normalised means parsed with :mod:`ast` and written out field by field
(:func:`normalised_source`): comments, formatting, line wrapping and docstrings (and any other bare
string statement) are not in it, nor the text of the messages of raised exceptions; every name,
operator and constant (coefficients, defaults of the model options, tables) is. The writer skips empty
and absent fields, so the key is the same on every Python from 3.11 on. A re-wrapped line or a fixed
comment keeps the key; a changed coefficient, operator or default changes it. The ROM
(``sim.rotor.rom.RomRotor``) refuses a database stamped with another key; the build's job cache
(``tools/jobcache.py``) is keyed by it.

**The numerical fingerprint** (:func:`fingerprint`, :data:`FINGERPRINT_VERSION`): what the full model
computes at two fixed reference cases (:data:`REFERENCE_CASES`: hover and an advance ratio of 0.3, at
fixed blade pitch, 1 g along the shaft, sea level), with the model options of the database's build:

* the periodic steady state (marched to a change of the revolution-mean loads below 1e-9): the mean of
  the six hub loads and the cosine and sine parts of their N_b/rev harmonic;
* the response from that periodic state to a simultaneous step of all inputs (collective, both cyclics,
  heave velocity, roll and pitch rate; :data:`STEP`): the six hub loads sampled 12 times per revolution
  over two revolutions -- it carries the dynamics (inflow lag, blade modes) that the periodic state does
  not.

``helisim build-db`` stores the fingerprint in the database's provenance (``model_fingerprint``).
:func:`compare_fingerprints` gives the largest deviation between two fingerprints, each quantity
normalised by the load scale of the case (forces by F, the thrust of C_T = 0.005 at sea level, moments
by F R), and names where it is; :data:`FINGERPRINT_TOL` (1e-6) is the limit. Round-off between machines
and a refactoring that does not change the arithmetic stay orders of magnitude below it.

**Re-stamping** (``sim.rotor.restamp``, ``helisim db restamp FILE``): when the key has changed but the
physics may not have (an option added whose default leaves the model as it was, a renamed variable),
the fingerprint is recomputed with the current code; only if it matches the stored one within the
tolerance is the provenance re-stamped with the current key, without rebuilding. The stored fingerprint
stays the build's (every later re-stamp is compared with what the build computed, so no drift
accumulates) and each re-stamp is recorded in ``provenance["restamps"]`` (from, to, largest
deviation). The database's coefficients are untouched; its content hash changes with the provenance,
and the ``.validation.json`` and ``.report.json`` beside it, which name the database by that hash, are
updated to it. A database stamped with the former byte-hash key (:func:`legacy_byte_version`, before
fingerprints existed) is migrated the same way if the model's sources are still byte-identical to those
it was built from: the fingerprint is then taken with the very code that built it.
"""

from __future__ import annotations

import ast
import hashlib
import json
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = [
    "MODEL_SOURCES",
    "FINGERPRINT_VERSION",
    "FINGERPRINT_TOL",
    "REFERENCE_CASES",
    "STEP",
    "normalised_source",
    "model_sources",
    "model_version",
    "legacy_byte_version",
    "build_model_version",
    "fingerprint",
    "compare_fingerprints",
    "FingerprintComparison",
]

_ROOT = Path(__file__).resolve().parents[2]

MODEL_SOURCES = ("sim/rotor/aeroelastic/*.py", "sim/rotor/contract.py", "sim/conventions.py")
"""Repo-relative globs of the modules the full model's physics is written in."""

KEY_PREFIX = "aeroelastic-ast-"
FINGERPRINT_VERSION = "helisim-fingerprint-1"
FINGERPRINT_TOL = 1e-6
"""Largest admissible deviation between two fingerprints (each quantity over its load scale)."""


class ReferenceCase(NamedTuple):
    """A fixed flight condition of the fingerprint: hub-wind flight parameters and blade pitch [deg]."""

    name: str
    mu: float
    mu_z: float
    theta0_deg: float
    theta1s_deg: float
    theta1c_deg: float


REFERENCE_CASES = (
    ReferenceCase("hover", 0.0, 0.005, 14.0, 0.8, -0.3),
    ReferenceCase("mu_0.30", 0.30, 0.01, 10.5, -1.5, 0.1),
)
"""The fingerprint's cases (blade pitch clipped into the aircraft's control ranges)."""

STEP = {"theta0_deg": 0.5, "theta1s_deg": 0.5, "theta1c_deg": -0.5, "w_m_s": 1.0, "p_rad_s": -0.05,
        "q_rad_s": 0.05}
"""The step of the inputs of the fingerprint's response (added together to the reference case)."""

RESPONSE_REVS = 2
RESPONSE_SAMPLES_PER_REV = 12
_RHO, _SOUND = 1.225, 340.294  # sea-level ISA [kg/m^3], [m/s]


# ============================================================================ the version key
def _is_bare_string(node) -> bool:
    return (isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
            and isinstance(node.value.value, str))


def _write(node, out: list, in_raise: bool = False) -> None:
    if isinstance(node, ast.AST):
        if in_raise and (isinstance(node, ast.JoinedStr)
                         or (isinstance(node, ast.Constant) and isinstance(node.value, str))):
            out.append("<message>")
            return
        if isinstance(node, ast.Constant):
            out.append(f"Constant({type(node.value).__name__}:{node.value!r})")
            return
        in_raise = in_raise or isinstance(node, ast.Raise)
        out.append(type(node).__name__ + "(")
        for name, value in ast.iter_fields(node):
            if value is None or (isinstance(value, list) and not value) or name == "type_comment":
                continue
            out.append(name + "=")
            _write(value, out, in_raise)
            out.append(",")
        out.append(")")
    elif isinstance(node, list):
        out.append("[")
        for v in node:
            if _is_bare_string(v):
                continue
            _write(v, out, in_raise)
            out.append(",")
        out.append("]")
    else:
        out.append(repr(node))


def normalised_source(source: str, where: str = "<source>") -> str:
    """The normalised syntax tree of Python ``source`` (see the module docstring)."""
    try:
        tree = ast.parse(source, filename=where)
    except SyntaxError as e:
        raise ValueError(f"{where}: not valid Python ({e.msg}, line {e.lineno})") from None
    out: list = []
    _write(tree, out)
    return "".join(out)


def model_sources(root=None) -> list[Path]:
    """The files of :data:`MODEL_SOURCES` under ``root`` (default: this repository), sorted."""
    root = Path(root) if root is not None else _ROOT
    files = set()
    for pattern in MODEL_SOURCES:
        files.update(root.glob(pattern))
    return sorted(files)


_TREE_CACHE: dict = {}


def _tree_digest(path: Path) -> str:
    st = path.stat()
    key = (str(path), st.st_mtime_ns, st.st_size)
    d = _TREE_CACHE.get(key)
    if d is None:
        text = path.read_text(encoding="utf-8")
        d = hashlib.sha256(normalised_source(text, str(path)).encode()).hexdigest()
        _TREE_CACHE[key] = d
    return d


def _numerics() -> dict:
    from rotor_db.jit import NUMBA_OPTIONS

    return {k: NUMBA_OPTIONS[k] for k in ("fastmath", "error_model")}


def model_version(root=None) -> str:
    """``aeroelastic-ast-<16 hex>``: the version key of the full model under ``root`` (default: this
    repository; see the module docstring)."""
    root = Path(root) if root is not None else _ROOT
    files = model_sources(root)
    if not files:
        raise FileNotFoundError(f"{root}: none of the full model's sources {MODEL_SOURCES} found")
    doc = {
        "modules": {p.relative_to(root).as_posix(): _tree_digest(p) for p in files},
        "numerics": _numerics(),
    }
    return KEY_PREFIX + hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def legacy_byte_version(root=None) -> str:
    """The former key, ``aeroelastic-<16 hex>`` over the bytes of ``sim/rotor/aeroelastic/*.py`` and
    ``sim/rotor/contract.py`` (to recognise a database stamped before fingerprints existed)."""
    root = Path(root) if root is not None else _ROOT
    files = sorted(list((root / "sim" / "rotor" / "aeroelastic").glob("*.py"))
                   + [root / "sim" / "rotor" / "contract.py"])
    h = hashlib.sha256()
    for p in files:
        h.update(str(p.relative_to(root)).encode() + b"\0" + p.read_bytes() + b"\0")
    return "aeroelastic-" + h.hexdigest()[:16]


def build_model_version(provenance: dict) -> str | None:
    """The key the database was built with (before any re-stamp): what its build's job cache is keyed
    by."""
    restamps = provenance.get("restamps") or []
    return restamps[0]["from"] if restamps else provenance.get("model_version")


# ============================================================================ the fingerprint
def _hub(mu: float, mu_z: float, omega_r: float, dw: float = 0.0, p: float = 0.0, q: float = 0.0):
    from sim.conventions import G0
    from sim.rotor.contract import HubMotion

    return HubMotion(vel=np.array([mu * omega_r, 0.0, -mu_z * omega_r + dw]),
                     omega_b=np.array([p, q, 0.0]), acc=np.array([0.0, 0.0, -G0]), alpha=np.zeros(3),
                     rho=_RHO, a=_SOUND)


def _controls(rotor, pitch_deg, omega):
    from sim.rotor.contract import RotorControls

    vals = [min(max(math.radians(v), lo), hi) for v, (lo, hi) in zip(pitch_deg, rotor.model.control_range,
                                                                     strict=True)]
    return RotorControls(vals[0], vals[1], vals[2], omega)


def fingerprint(aircraft=None, options: dict | None = None) -> dict:
    """The numerical fingerprint (see the module docstring) of the full model for ``aircraft`` (an
    ``AircraftConfig``, a path, or None for the shipped Bo-105) with the model options ``options`` (the
    ``[model]`` table of a build config: ``ModelOptions`` overrides). JSON-able."""
    from sim.rotor.aeroelastic.params import ModelOptions
    from sim.rotor.aeroelastic.rotor import AeroelasticRotor
    from sim.rotor.aeroelastic.trim import periodic_state

    opts = dict(options or {})
    unknown = sorted(set(opts) - set(ModelOptions._fields))
    if unknown:
        raise ValueError(f"fingerprint: unknown model option(s) {unknown}; known: "
                         f"{list(ModelOptions._fields)}")
    rotor = AeroelasticRotor(aircraft, ModelOptions(**opts))
    m = rotor.model
    omega, radius = m.omega, m.radius
    force = _RHO * math.pi * radius**2 * (omega * radius) ** 2 * 0.005
    scale = np.array([force] * 3 + [force * radius] * 3)
    n = rotor.steps_per_rev
    every = max(1, n // RESPONSE_SAMPLES_PER_REV)
    cases = {}
    for case in REFERENCE_CASES:
        rotor.reset()
        hub = _hub(case.mu, case.mu_z, omega * radius)
        c0 = _controls(rotor, (case.theta0_deg, case.theta1s_deg, case.theta1c_deg), omega)
        per = periodic_state(rotor, hub, c0, tol=1e-9, per_tol=1e-6, max_revs=400)
        X = np.fft.rfft(per.rev.hub, axis=0) / n
        nb = rotor.nb
        hub_s = _hub(case.mu, case.mu_z, omega * radius, STEP["w_m_s"], STEP["p_rad_s"], STEP["q_rad_s"])
        c1 = _controls(rotor, (math.degrees(c0.theta0) + STEP["theta0_deg"],
                               math.degrees(c0.theta1s) + STEP["theta1s_deg"],
                               math.degrees(c0.theta1c) + STEP["theta1c_deg"]), omega)
        resp = rotor.march(hub_s, c1, RESPONSE_REVS * n)
        cases[case.name] = {
            "condition": case._asdict(),
            "controls_rad": [c0.theta0, c0.theta1s, c0.theta1c],
            "revolutions": int(per.n_revs),
            "mean": per.mean.tolist(),
            "nbrev_cos": (2.0 * X[nb].real).tolist(),
            "nbrev_sin": (-2.0 * X[nb].imag).tolist(),
            "response": resp.hub[every - 1 :: every].tolist(),
        }
    return {
        "version": FINGERPRINT_VERSION,
        "options": opts,
        "aircraft": rotor.config.name,
        "scale": scale.tolist(),
        "step": dict(STEP),
        "cases": cases,
    }


class FingerprintComparison(NamedTuple):
    """Largest normalised deviation between two fingerprints and where it is; ``per_case`` maps each
    case to its largest deviation per quantity (mean, nbrev_cos, nbrev_sin, response)."""

    max_deviation: float
    where: str
    stored: float
    current: float
    per_case: dict

    @property
    def matches(self) -> bool:
        return self.max_deviation <= FINGERPRINT_TOL

    def table(self) -> str:
        """Plain-text table of the deviations per case and quantity."""
        qs = ("mean", "nbrev_cos", "nbrev_sin", "response")
        lines = [f"{'case':10s} " + " ".join(f"{q:>10s}" for q in qs)]
        for name, d in self.per_case.items():
            lines.append(f"{name:10s} " + " ".join(f"{d[q]:10.2e}" for q in qs))
        return "\n".join(lines)


_LOADS = ("X", "Y", "Z", "L", "M", "N")


def compare_fingerprints(stored: dict, current: dict) -> FingerprintComparison:
    """Compare two fingerprints (see the module docstring); ``ValueError`` if they are not comparable
    (another fingerprint version, other cases or model options)."""
    for k in ("version", "options", "aircraft"):
        if stored.get(k) != current.get(k):
            raise ValueError(f"fingerprints not comparable: {k} {stored.get(k)!r} (stored) against "
                             f"{current.get(k)!r} (current)")
    if set(stored["cases"]) != set(current["cases"]):
        raise ValueError(f"fingerprints not comparable: cases {sorted(stored['cases'])} (stored) against "
                         f"{sorted(current['cases'])} (current)")
    scale = np.asarray(stored["scale"], dtype=float)
    worst = (-1.0, "", math.nan, math.nan)
    per_case = {}
    for name in stored["cases"]:
        a, b = stored["cases"][name], current["cases"][name]
        per_case[name] = {}
        for q in ("mean", "nbrev_cos", "nbrev_sin", "response"):
            sa, sb = np.asarray(a[q], dtype=float), np.asarray(b[q], dtype=float)
            if sa.shape != sb.shape:
                raise ValueError(f"fingerprints not comparable: case {name} {q} has shape {sa.shape} "
                                 f"(stored) against {sb.shape} (current)")
            dev = np.abs(sb - sa) / scale
            k = int(np.argmax(dev))
            per_case[name][q] = float(dev.flat[k])
            if dev.flat[k] > worst[0]:
                idx = np.unravel_index(k, dev.shape)
                sample = f" sample {idx[0]}" if dev.ndim == 2 else ""
                worst = (float(dev.flat[k]), f"case {name}, {q}{sample}, hub load {_LOADS[idx[-1]]}",
                         float(sa[idx]), float(sb[idx]))
    return FingerprintComparison(worst[0], worst[1], worst[2], worst[3], per_case)

"""The rotor database: one versioned, self-describing, pickle-free file; :class:`RotorDatabase` in memory.

File format (``FORMAT = "rotor_db"``, ``VERSION = 1``): a numpy ``.npz`` archive holding

* ``header``: a uint8 array, the UTF-8 bytes of a JSON document with the parameter names, units, degrees,
  knots and envelope; input and output names and units; the model structure (pole groups, orders, which
  polynomial terms); the list of arrays with their shapes and dtypes; the fit metrics; the provenance
  (build config, code version, creation time) and ``content_sha256``;
* the coefficient arrays ``beta omega C A0 A1 A2 f0 x0 f0_rho A0_rho`` (float64, last axis = tensor b-spline
  basis; a file without the density correction ``f0_rho A0_rho`` reads them as zeros).

``content_sha256`` is SHA-256 over the canonical header JSON (sorted keys, without the hash itself) and
then, in sorted name order, each array's name, dtype, shape and C-ordered bytes. Loading
(``np.load(..., allow_pickle=False)``) checks the format name, version, array list, shapes, dtypes,
finiteness and the hash, and names the file and the key that is wrong. Writing is atomic
(:mod:`rotor_db.atomic`): on any failure an existing destination is left untouched.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rotor_db import model as _model
from rotor_db.atomic import atomic_write
from rotor_db.bspline import TensorBasis, make_tensor_basis
from rotor_db.model import ModelCoefficients, ModelStructure, expected_shapes

__all__ = ["RotorDatabase", "FORMAT", "VERSION", "content_hash"]

FORMAT = "rotor_db"
VERSION = 1
CODE_VERSION = "rotor_db 0.1.0"


@dataclass
class RotorDatabase:
    """A parametric state-space model H(s; p) with names, units, metrics and provenance (SI inside)."""

    basis: TensorBasis
    structure: ModelStructure
    coefs: ModelCoefficients
    param_names: tuple[str, ...]
    param_units: tuple[str, ...]
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    metrics: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        self.validate()

    # ------------------------------------------------------------------ checks
    def validate(self, where: str = "RotorDatabase") -> None:
        st, b = self.structure, self.basis
        for name, vals, n in (
            ("param_names", self.param_names, b.n_params),
            ("param_units", self.param_units, b.n_params),
            ("input_names", self.input_names, st.n_inputs),
            ("input_units", self.input_units, st.n_inputs),
            ("output_names", self.output_names, st.n_outputs),
            ("output_units", self.output_units, st.n_outputs),
        ):
            if len(vals) != n:
                raise ValueError(f"{where}: {name} has {len(vals)} entries, expected {n}")
        for name, shape in expected_shapes(st, b.n_total).items():
            a = getattr(self.coefs, name)
            if not isinstance(a, np.ndarray) or a.dtype != np.float64:
                raise ValueError(
                    f"{where}: array {name!r} must be float64, got {getattr(a, 'dtype', type(a))}"
                )
            if a.shape != shape:
                raise ValueError(f"{where}: array {name!r} has shape {a.shape}, expected {shape}")
            if not np.all(np.isfinite(a)):
                bad = np.argwhere(~np.isfinite(a))[0].tolist()
                raise ValueError(f"{where}: array {name!r} has a non-finite value at index {bad}")

    # ------------------------------------------------------------------ evaluation
    @property
    def envelope(self) -> np.ndarray:
        """(n_par, 2) [lo, hi] of each parameter (SI)."""
        return np.stack([self.basis.lo, self.basis.hi], axis=1)

    def matrices(self, p) -> dict:
        """A, B, C, A0, A1, A2, f0, x0 at p (clamped; ``clamped`` says which parameters were)."""
        return _model.evaluate_matrices(self.basis, self.structure, self.coefs, p)

    def frequency_response(self, points, omega) -> np.ndarray:
        """H(i omega; p): points (n_pts, n_par), omega [rad/s] (n_f,) or (n_in, n_f).

        Returns (n_pts, n_out, n_in, n_f) complex."""
        return _model.frequency_response(
            self.basis, self.structure, self.coefs, points, 1j * np.asarray(omega)
        )

    def pole_terms(self, points, omega) -> tuple:
        """Each pole's own term of H(i omega; p): (T (n_pts, n_out, n_blocks, n_f), input of each block);
        see ``rotor_db.model.pole_terms``."""
        return _model.pole_terms(self.basis, self.structure, self.coefs, points, 1j * np.asarray(omega))

    def poles(self, points) -> np.ndarray:
        """Poles (n_pts, n_poles), upper member of each complex pair."""
        return _model.poles_at(self.basis, self.structure, self.coefs, points)

    # ------------------------------------------------------------------ file
    def header(self) -> dict:
        b, st = self.basis, self.structure
        params = []
        for d in range(b.n_params):
            params.append(
                {
                    "name": self.param_names[d],
                    "unit": self.param_units[d],
                    "degree": int(b.degree[d]),
                    "knots": [float(v) for v in b.knot_vector(d)],
                    "envelope": [float(b.lo[d]), float(b.hi[d])],
                }
            )
        arrays = {n: {"shape": list(a.shape), "dtype": str(a.dtype)} for n, a in self.coefs.as_dict().items()}
        return {
            "format": FORMAT,
            "version": VERSION,
            "parameters": params,
            "inputs": [
                {"name": n, "unit": u} for n, u in zip(self.input_names, self.input_units, strict=True)
            ],
            "outputs": [
                {"name": n, "unit": u} for n, u in zip(self.output_names, self.output_units, strict=True)
            ],
            "structure": st.to_json(),
            "arrays": arrays,
            "metrics": _jsonable(self.metrics),
            "provenance": _jsonable(self.provenance),
        }

    def save(self, path) -> Path:
        """Write atomically to ``path`` (.npz). Returns the path. Adds ``created_utc`` and the hash."""
        path = Path(path)
        self.validate(where=str(path))
        hdr = self.header()
        hdr["provenance"].setdefault("code_version", CODE_VERSION)
        hdr["provenance"].setdefault("created_utc", _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"))
        arrays = {n: np.ascontiguousarray(a) for n, a in self.coefs.as_dict().items()}
        hdr["content_sha256"] = content_hash(hdr, arrays)
        raw = np.frombuffer(json.dumps(hdr, sort_keys=True).encode("utf-8"), dtype=np.uint8)

        def write(f):
            np.savez(f, header=raw, **arrays)

        atomic_write(path, write)
        self.provenance = hdr["provenance"]
        return path

    @classmethod
    def load(cls, path) -> RotorDatabase:
        """Read and validate a database file; raises ValueError naming the file and what is wrong."""
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such rotor database file")
        if not zipfile.is_zipfile(path):
            raise ValueError(
                f"{path}: not a rotor database: not a .npz (zip) archive (truncated or another file type)"
            )
        try:
            with np.load(path, allow_pickle=False) as z:
                contents = {k: z[k] for k in z.files}
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, KeyError) as e:
            raise ValueError(
                f"{path}: not a readable rotor database (.npz archive): {type(e).__name__}: {e}"
            ) from None
        if "header" not in contents:
            raise ValueError(f"{path}: missing the 'header' array (not a rotor database file)")
        try:
            hdr = json.loads(bytes(contents.pop("header").astype(np.uint8)).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: header is not valid UTF-8 JSON: {e}") from None
        if not isinstance(hdr, dict) or hdr.get("format") != FORMAT:
            raise ValueError(
                f"{path}: header 'format' is {hdr.get('format') if isinstance(hdr, dict) else hdr!r}, "
                f"expected {FORMAT!r}"
            )
        if hdr.get("version") != VERSION:
            raise ValueError(
                f"{path}: header 'version' is {hdr.get('version')!r}; this code reads version {VERSION}"
            )
        try:
            params = hdr["parameters"]
            basis = make_tensor_basis([p["knots"] for p in params], [p["degree"] for p in params])
            st = ModelStructure.from_json(hdr["structure"])
            inputs, outputs = hdr["inputs"], hdr["outputs"]
            stored_hash = hdr["content_sha256"]
            declared = hdr["arrays"]
        except (KeyError, TypeError) as e:
            raise ValueError(f"{path}: header is missing or has a malformed key: {e}") from None
        except ValueError as e:
            raise ValueError(f"{path}: header: {e}") from None
        expected = expected_shapes(st, basis.n_total)
        # a file from before the density correction lacks its arrays: they read as zeros (no correction)
        missing = sorted(set(expected) - set(contents) - set(ModelCoefficients.OPTIONAL))
        extra = sorted(set(contents) - set(expected))
        if missing or extra:
            raise ValueError(f"{path}: arrays missing {missing} / unexpected {extra}")
        for n, shape in expected.items():
            if n not in contents:
                continue
            a = contents[n]
            if a.dtype != np.float64:
                raise ValueError(f"{path}: array {n!r} has dtype {a.dtype}, expected float64")
            if a.shape != shape or list(a.shape) != list(declared.get(n, {}).get("shape", [])):
                raise ValueError(
                    f"{path}: array {n!r} has shape {a.shape}; header declares "
                    f"{declared.get(n, {}).get('shape')} and the structure needs {shape}"
                )
        hdr_wo = {k: v for k, v in hdr.items() if k != "content_sha256"}
        actual = content_hash(hdr_wo, contents)
        if actual != stored_hash:
            raise ValueError(
                f"{path}: content hash mismatch (stored {str(stored_hash)[:16]}..., "
                f"computed {actual[:16]}...): the file is corrupt or was edited"
            )
        co = ModelCoefficients(**{n: contents[n] for n in ModelCoefficients.NAMES if n in contents})
        return cls(
            basis=basis,
            structure=st,
            coefs=co,
            param_names=tuple(p["name"] for p in params),
            param_units=tuple(p["unit"] for p in params),
            input_names=tuple(i["name"] for i in inputs),
            input_units=tuple(i["unit"] for i in inputs),
            output_names=tuple(o["name"] for o in outputs),
            output_units=tuple(o["unit"] for o in outputs),
            metrics=hdr.get("metrics", {}),
            provenance=hdr.get("provenance", {}),
        )

    def summary(self) -> dict:
        """A JSON-able summary (what ``helisim db inspect`` prints)."""
        h = self.header()
        st = self.structure
        return {
            "format": FORMAT,
            "version": VERSION,
            "parameters": h["parameters"],
            "inputs": h["inputs"],
            "outputs": h["outputs"],
            "n_states": st.n_states,
            "n_poles": st.n_poles,
            "structure": st.to_json(),
            "n_basis": int(self.basis.n_total),
            "metrics": h["metrics"],
            "provenance": h["provenance"],
        }


def content_hash(header_without_hash: dict, arrays: dict) -> str:
    """SHA-256 over the canonical header JSON and the arrays (sorted by name: name, dtype, shape, bytes)."""
    h = hashlib.sha256()
    h.update(json.dumps(header_without_hash, sort_keys=True).encode("utf-8"))
    for n in sorted(arrays):
        a = np.ascontiguousarray(arrays[n])
        h.update(n.encode())
        h.update(str(a.dtype).encode())
        h.update(str(tuple(a.shape)).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.floating | float):
        v = float(obj)
        return v if np.isfinite(v) else str(v)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj

"""Reading TOML files: the one validation helper of every file helisim reads (scenarios, aircraft, rotor
database build configs, rotor-run scenarios, and every new format).

Every error is a :class:`ConfigError` (or a subclass a loader chooses) whose message starts with the file
and the key path: ``scenarios/x.toml: inputs[2].amplitude_deg: expected a number, got 'big'``.

The keys of a table are checked before its values (:meth:`Table.check_keys`), unknown keys before missing
ones, so that a misspelt key is reported as what it is, with the closest valid key (:func:`closest_key`,
``difflib``): ``scenarios/x.toml: duraton_s: unknown key; did you mean duration_s?``. A valid quantity with
another unit suffix is named as such: ``initial.speed_kt: wrong unit: this quantity is given as
'speed_kn'``. :meth:`Table.finish` then rejects the keys the reader did not use.

Units are part of the key names (:data:`UNITS`); :meth:`Table.number` reads ``<base>_<unit>`` and
returns SI (degrees to radians, knots to m/s, ...). A loader reads a file like this::

    doc = read_toml(path, "campaign file")
    top = Table(doc, path)
    top.check_keys(("name", "duration_s", "runs"))
    name = top.string("name", "campaign")                      # "campaign" when absent
    duration = top.number("duration", "s", 30.0, gt=0.0)       # 30 s when absent
    for run in top.array_of_tables("runs"):                   # runs[0], runs[1], ... in messages
        run.check_keys(("speed_kn", "label"))
        speed = run.number("speed", "kn", ge=0.0)              # required: "runs[1].speed_kn: missing key"
        label = run.string("label", "")
        run.finish()                                          # a key no getter read is an error
    top.finish()
"""

from __future__ import annotations

import difflib
import math
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sim.conventions import DEG, FPM, KT

__all__ = [
    "ConfigError",
    "UNITS",
    "MISSING",
    "Table",
    "read_toml",
    "check_keys",
    "closest_key",
    "similarity",
    "key_problem",
    "unit_base",
]


class ConfigError(ValueError):
    """A configuration file or value is invalid: missing, unknown, of the wrong type or non-physical.

    The message always names the file and the key path.
    """


# key unit suffix -> factor to SI
UNITS: dict[str, float] = {
    "s": 1.0,
    "m": 1.0,
    "kn": KT,
    "fpm": FPM,
    "deg": DEG,
    "deg_s": DEG,
    "rad": 1.0,
    "rad_s": 1.0,
    "hz": 2.0 * math.pi,
    "m_s": 1.0,
    "kn_s": KT,
    "k": 1.0,  # a temperature difference [K]
    # SI units as they appear in key names (no conversion)
    "kg": 1.0,
    "kg_m": 1.0,
    "kg_m2": 1.0,
    "kg_m3": 1.0,
    "m2": 1.0,
    "N": 1.0,
    "N_m": 1.0,
    "N_m_per_rad": 1.0,
    "W": 1.0,
    "per_rad": 1.0,
    "r_over_R": 1.0,
    "nd": 1.0,
}

MISSING: Any = object()
"""The default of a required key."""

_CLOSE = 0.6  # difflib similarity above which a valid key is offered as the one meant


def read_toml(path: str | Path, what: str = "file", error: type[ConfigError] = ConfigError,
              missing: type[Exception] = FileNotFoundError) -> dict:
    """The parsed TOML document of ``path``; ``what`` names the kind of file in the messages.

    Raises ``missing`` when the file does not exist and ``error`` when it is not TOML.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        raise missing(f"{path}: {what} not found") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{path}: not valid TOML: {e}") from None
    except UnicodeDecodeError as e:
        raise error(f"{path}: not valid TOML (not UTF-8 text): {e}") from None


def unit_base(key: str) -> str | None:
    """The quantity of a key with a unit suffix (``speed_kn`` -> ``speed``), else None."""
    for u in sorted(UNITS, key=len, reverse=True):
        if key.endswith("_" + u) and len(key) > len(u) + 1:
            return key[: -len(u) - 1]
    return None


def similarity(a: str, b: str) -> float:
    """How alike two keys are, 0..1: difflib's ratio, taken both ways (it is not symmetric)."""
    return max(difflib.SequenceMatcher(None, a, b).ratio(), difflib.SequenceMatcher(None, b, a).ratio())


def closest_key(key: str, valid: Iterable[str]) -> str | None:
    """The valid key most similar to ``key`` (:func:`similarity` at least 0.6; the first in sorted order
    of equally similar ones), else None."""
    best = max(sorted(set(valid)), key=lambda v: similarity(key, v), default=None)
    return best if best is not None and similarity(key, best) >= _CLOSE else None


def key_problem(key: str, valid: Iterable[str]) -> str:
    """What is wrong with ``key``, which is not one of ``valid``: the message of its error.

    A valid quantity with another unit suffix (or none) gives ``wrong unit: this quantity is given as
    'speed_kn'``; else the closest valid key ``unknown key; did you mean duration_s?``; else the list of
    valid keys.
    """
    valid = sorted(set(valid))
    base, variants = "", []
    for d in valid:  # the valid keys of the longest quantity name that key starts with
        b = unit_base(d)
        if b and (key == b or key.startswith(b + "_")) and len(b) >= len(base):
            variants = ([] if len(b) > len(base) else variants) + [d]
            base = b
    if variants:
        return "wrong unit: this quantity is given as " + " or ".join(repr(d) for d in variants)
    kb = unit_base(key)
    if kb in valid:  # e.g. amplitude_deg where the value is normalised travel (amplitude)
        return f"wrong unit: this quantity is given as {kb!r} (no unit suffix)"
    near = closest_key(key, valid)
    if near is not None:
        return f"unknown key; did you mean {near}?"
    return f"unknown key (allowed here: {', '.join(valid) or 'none'})"


def check_keys(table: dict, allowed: Iterable[str], required: Iterable[str] = (), *, path: str | Path,
               prefix: str = "", error: type[ConfigError] = ConfigError) -> None:
    """Reject the first key of ``table`` that is not ``allowed`` (:func:`key_problem`), then the first
    ``required`` key it lacks; messages ``<path>: <prefix>.<key>: ...``."""
    allowed = set(allowed)
    for k in table:
        if k not in allowed:
            raise error(f"{path}: {_join(prefix, k)}: {key_problem(k, allowed)}")
    for k in required:
        if k not in table:
            raise error(f"{path}: {_join(prefix, k)}: missing key")


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def _describe(v: Any) -> str:
    return repr(v) if isinstance(v, str) else f"{type(v).__name__} {v!r}"


class Table:
    """One TOML table of a file, read key by key.

    ``path`` names the file and ``prefix`` the table's key path in every message (``inputs[2]``; "" for the
    top level); ``error`` is the exception class raised (a :class:`ConfigError`). The typed getters return
    SI values and record the keys they were asked about; :meth:`check_keys` checks the table's keys up
    front, :meth:`finish` rejects what no getter used.
    """

    def __init__(self, table: Any, path: str | Path, prefix: str = "",
                 error: type[ConfigError] = ConfigError):
        self.path, self.prefix, self.error_class = str(path), prefix, error
        if not isinstance(table, dict):
            raise error(f"{path}: {prefix or '(top level)'}: expected a table, got {_describe(table)}")
        self.t = table
        self.used: set[str] = set()
        self.declared: set[str] = set()  # every key a getter asked about: for "wrong unit" hints
        self.allowed: frozenset[str] | None = None  # the keys of check_keys

    # ------------------------------------------------------------------ keys
    def key(self, k: str) -> str:
        """The key path of ``k`` in this table (``inputs[2].amplitude``)."""
        return _join(self.prefix, k)

    def error(self, k: str, msg: str) -> ConfigError:
        """The error about key ``k`` of this table: ``<path>: <key path>: <msg>``."""
        return self.error_class(f"{self.path}: {self.key(k)}: {msg}")

    def check_keys(self, allowed: Iterable[str], required: Iterable[str] = ()) -> None:
        """Reject a key that is not ``allowed`` (named with the closest valid one), then a missing
        ``required`` one: call it before reading values, so that a misspelt key is not reported as the
        missing key it was meant to be."""
        self.allowed = frozenset(allowed)
        check_keys(self.t, self.allowed, required, path=self.path, prefix=self.prefix, error=self.error_class)

    def has(self, k: str) -> bool:
        self.declared.add(k)
        return k in self.t

    def get(self, k: str, default: Any = MISSING) -> Any:
        """The raw value of ``k`` (marked used), ``default`` when absent; missing and no default: error."""
        self.used.add(k)
        self.declared.add(k)
        if k in self.t:
            return self.t[k]
        if default is MISSING:
            raise self.error(k, "missing key")
        return default

    def finish(self) -> None:
        """Reject the first key no getter used (a key of another variant of this table, or a wrong unit)."""
        if self.allowed is not None and not self.declared <= self.allowed | self.used:
            raise AssertionError(f"{self.path}: [{self.prefix}]: keys read but not in check_keys: "
                                 f"{sorted(self.declared - self.allowed - self.used)}")
        for k in self.t:
            if k in self.used:
                continue
            why = key_problem(k, self.declared)
            if not why.startswith("wrong unit") and self.allowed is not None and k in self.allowed:
                why = f"not used here (the keys here: {', '.join(sorted(self.declared))})"
            raise self.error(k, why)

    # ------------------------------------------------------------------ values
    def _wrong_unit(self, base: str, unit: str) -> None:
        """Raise when ``base`` is given with another unit suffix than ``unit`` (or without one)."""
        for k in self.t:
            if k.startswith(base + "_") and k[len(base) + 1 :] in UNITS and k not in self.used:
                want = base + ("_" + unit if unit else "")
                raise self.error(k, f"wrong unit: this quantity is given as {want!r}")
        if unit and base in self.t:
            raise self.error(base, f"missing unit: give it as {base}_{unit}")

    def number(self, base: str, unit: str = "", default: Any = MISSING, *, gt=None, ge=None, lt=None, le=None,
               integer: bool = False) -> Any:
        """Read ``<base>_<unit>`` (``base`` when ``unit`` is ""), bounds in the TOML unit; return it in SI
        (an int with ``integer``), or ``default`` when absent."""
        k, v = self._value(base, unit, default)
        if k not in self.t:
            return v
        return self._check_number(k, v, unit, gt, ge, lt, le, integer)

    def _value(self, base: str, unit: str, default: Any) -> tuple[str, Any]:
        """(key, raw value or ``default``) of ``<base>_<unit>``, after the check for another unit."""
        k = base + ("_" + unit if unit else "")
        if k not in self.t:
            self._wrong_unit(base, unit)
        return k, self.get(k, default)

    def _check_number(self, k, v, unit, gt, ge, lt, le, integer):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(k, f"expected a number, got {_describe(v)}")
        if integer and not isinstance(v, int):
            raise self.error(k, f"expected an integer, got {v!r}")
        x = float(v)
        if not math.isfinite(x):
            raise self.error(k, f"value {v!r} is not finite")
        for op, b, ok in (
            (">", gt, lambda b: x > b),
            (">=", ge, lambda b: x >= b),
            ("<", lt, lambda b: x < b),
            ("<=", le, lambda b: x <= b),
        ):
            if b is not None and not ok(b):
                raise self.error(k, f"value {v!r} is out of range (must be {op} {b:g})")
        return int(v) if integer else x * UNITS.get(unit, 1.0)

    def numbers(self, base: str, unit: str = "", default: Any = MISSING, *, min_len: int = 1,
                length: int | None = None, gt=None, ge=None, lt=None, le=None) -> Any:
        """Read a list of numbers ``<base>_<unit>`` (element-wise bounds in the TOML unit) as a tuple in SI;
        at least ``min_len`` values, exactly ``length`` when given."""
        k, v = self._value(base, unit, default)
        if k not in self.t:
            return v
        if not isinstance(v, list):
            raise self.error(k, f"expected a list of numbers, got {_describe(v)}")
        if length is not None and len(v) != length:
            raise self.error(k, f"expected {length} values, got {len(v)}")
        if len(v) < min_len:
            raise self.error(k, f"expected at least {min_len} values, got {len(v)}")
        return tuple(self._check_number(f"{k}[{i}]", x, unit, gt, ge, lt, le, False) for i, x in enumerate(v))

    def number_or_numbers(self, base: str, unit: str = "", default: Any = MISSING, **bounds) -> Any:
        """A number, or a list of numbers (a tuple), in SI."""
        k = base + ("_" + unit if unit else "")
        if isinstance(self.t.get(k), list):
            return self.numbers(base, unit, default, **bounds)
        bounds.pop("min_len", None)
        bounds.pop("length", None)
        return self.number(base, unit, default, **bounds)

    def string(self, k: str, default: Any = MISSING, choices: Iterable[str] | None = None) -> Any:
        v = self.get(k, default)
        if k not in self.t:
            return v
        if not isinstance(v, str) or not v.strip():
            raise self.error(k, f"expected a non-empty string, got {_describe(v)}")
        if choices is not None and v not in choices:
            raise self.error(k, f"{v!r} is not one of {', '.join(choices)}")
        return v

    def strings(self, k: str, default: Any = (), choices: Iterable[str] | None = None) -> tuple[str, ...]:
        v = self.get(k, default)
        if k not in self.t:
            return tuple(v)
        if not isinstance(v, list):
            raise self.error(k, f"expected a list of strings, got {_describe(v)}")
        for i, s in enumerate(v):
            if not isinstance(s, str):
                raise self.error(f"{k}[{i}]", f"expected a string, got {_describe(s)}")
            if choices is not None and s not in choices:
                raise self.error(f"{k}[{i}]", f"{s!r} is not one of {', '.join(choices)}")
        if len(set(v)) != len(v):
            raise self.error(k, "duplicate entries")
        return tuple(v)

    def boolean(self, k: str, default: Any = MISSING) -> bool:
        v = self.get(k, default)
        if not isinstance(v, bool):
            raise self.error(k, f"expected true or false, got {_describe(v)}")
        return v

    def table(self, k: str, required: bool = False) -> Table | None:
        """The sub-table ``[prefix.k]`` (None when absent and not required)."""
        self.used.add(k)
        self.declared.add(k)
        if k not in self.t:
            if required:
                raise self.error_class(f"{self.path}: missing table [{self.key(k)}]")
            return None
        return Table(self.t[k], self.path, self.key(k), self.error_class)

    def array_of_tables(self, k: str) -> list[Table]:
        """The tables of ``[[prefix.k]]`` (``k[0]``, ``k[1]``, ... in messages); [] when absent."""
        self.used.add(k)
        self.declared.add(k)
        v = self.t.get(k, [])
        if not isinstance(v, list):
            raise self.error(k, f"expected an array of tables ([[{self.key(k)}]]), got {_describe(v)}")
        return [Table(x, self.path, f"{self.key(k)}[{i}]", self.error_class) for i, x in enumerate(v)]

"""Declarative validation of TOML tables into frozen dataclasses.

A dataclass field declares its unit and admissible range with :func:`spec`; :func:`parse_table` reads one
TOML table into the dataclass, converting degrees to radians, checking every value (type, finite, range,
list length) and rejecting missing and unknown keys. Every error names the file and the dotted key.

The TOML key of a field is ``name + suffix``: a field ``twist`` with ``unit="deg"`` is read from
``twist_deg`` and stored in radians; ``radius`` with ``unit="m"`` from ``radius_m``. Fields whose name
already ends with the unit (``stations_r_over_R``) use ``suffix=""``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

__all__ = ["ConfigError", "spec", "parse_table", "toml_key"]


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or non-physical.

    The message always names the file and the dotted key.
    """


_DEG = math.pi / 180.0


def spec(
    unit: str,
    *,
    suffix: str | None = None,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    kind: str = "float",
    length: int | None = None,
    default: Any = dataclasses.MISSING,
    doc: str = "",
):
    """A dataclass field with its unit and admissible range.

    Parameters
    ----------
    unit : str
        Unit of the stored (SI) value; ``"deg"`` means the TOML value is in degrees and is stored in rad.
    suffix : str, optional
        TOML key suffix; default ``"_" + unit`` (``""`` when unit is ``"-"``).
    gt, ge, lt, le : float, optional
        Bounds on the value in the TOML unit (degrees for angles), applied element-wise for lists.
    kind : {"float", "int", "str", "floats", "float_or_floats"}
        Expected type; ``floats`` is a list of numbers, ``float_or_floats`` a number or a list.
    length : int, optional
        Required list length for list kinds.
    """
    meta = dict(unit=unit, suffix=suffix, gt=gt, ge=ge, lt=lt, le=le, kind=kind, length=length, doc=doc)
    if default is dataclasses.MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, list):
        return dataclasses.field(default_factory=lambda: tuple(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def toml_key(f: dataclasses.Field) -> str:
    """The TOML key of a dataclass field declared with :func:`spec`."""
    meta = f.metadata
    suffix = meta.get("suffix")
    if suffix is None:
        unit = meta.get("unit", "-")
        suffix = "" if unit in ("-", "") else "_" + unit
    return f.name + suffix


def _check_number(value: Any, where: str, meta: dict, integer: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
    if integer and not isinstance(value, int):
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{where}: value {value!r} is not finite")
    for op, bound, ok in (
        ("> ", meta["gt"], lambda a, b: a > b),
        (">= ", meta["ge"], lambda a, b: a >= b),
        ("< ", meta["lt"], lambda a, b: a < b),
        ("<= ", meta["le"], lambda a, b: a <= b),
    ):
        if bound is not None and not ok(v, bound):
            raise ConfigError(f"{where}: value {value!r} is out of range (must be {op}{bound})")
    return v


def _convert(value: Any, where: str, meta: dict) -> Any:
    kind = meta["kind"]
    scale = _DEG if meta["unit"] == "deg" else 1.0
    if kind == "str":
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{where}: expected a non-empty string, got {value!r}")
        return value
    if kind == "int":
        return int(_check_number(value, where, meta, integer=True))
    if kind == "float":
        return _check_number(value, where, meta, integer=False) * scale
    if kind in ("floats", "float_or_floats"):
        if kind == "float_or_floats" and not isinstance(value, list):
            return _check_number(value, where, meta, integer=False) * scale
        if not isinstance(value, list):
            raise ConfigError(f"{where}: expected a list of numbers, got {value!r}")
        if not value:
            raise ConfigError(f"{where}: the list is empty")
        if meta["length"] is not None and len(value) != meta["length"]:
            raise ConfigError(f"{where}: expected {meta['length']} values, got {len(value)}: {value!r}")
        return tuple(
            _check_number(v, f"{where}[{i}]", meta, integer=False) * scale for i, v in enumerate(value)
        )
    raise AssertionError(kind)


def parse_table(cls, table: Any, path: str | Path, prefix: str):
    """Read the TOML ``table`` at dotted key ``prefix`` of file ``path`` into dataclass ``cls``.

    Nested dataclass fields (declared without :func:`spec`, with a dataclass type) are parsed from
    sub-tables of the same name. ``source`` strings are kept when the dataclass has a ``source`` field.
    Raises :class:`ConfigError` naming the file and key for every problem.
    """
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [{prefix}] must be a table, got {type(table).__name__}")
    values: dict[str, Any] = {}
    seen: set[str] = set()
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.type) or (
                isinstance(f.type, type) and dataclasses.is_dataclass(f.type)):
            sub_cls = f.type
        else:
            sub_cls = _resolve(cls, f)
        if sub_cls is not None:
            key = f.name
            seen.add(key)
            if key not in table:
                raise ConfigError(f"{path}: missing table [{prefix}.{key}]")
            values[f.name] = parse_table(sub_cls, table[key], path, f"{prefix}.{key}")
            continue
        if not f.metadata:
            # plain bookkeeping fields such as `source`
            key = f.name
            seen.add(key)
            if key in table:
                values[f.name] = str(table[key])
            elif f.default is dataclasses.MISSING:
                raise ConfigError(f"{path}: missing key {prefix}.{key}")
            continue
        key = toml_key(f)
        seen.add(key)
        where = f"{path}: {prefix}.{key}"
        if key not in table:
            if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
                continue
            raise ConfigError(f"{path}: missing key {prefix}.{key} [{f.metadata['unit']}]")
        values[f.name] = _convert(table[key], where, dict(f.metadata))
    unknown = sorted(set(table) - seen)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) in [{prefix}]: {', '.join(unknown)}")
    try:
        return cls(**values)
    except ConfigError as e:
        raise ConfigError(f"{path}: [{prefix}] {e}") from None


def _resolve(cls, f: dataclasses.Field):
    """Return the dataclass type of a nested field (annotations may be strings), else None."""
    import sys
    import typing

    if f.metadata:
        return None
    hints = typing.get_type_hints(cls, vars(sys.modules[cls.__module__]))
    t = hints.get(f.name)
    if isinstance(t, type) and dataclasses.is_dataclass(t):
        return t
    return None

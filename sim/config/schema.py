"""Declarative validation of TOML tables into frozen dataclasses.

A dataclass field declares its unit and admissible range with :func:`spec`; :func:`parse_table` reads one
TOML table into the dataclass with :class:`sim.config.toml_tables.Table`: unknown keys first (named with
the closest valid one), then missing ones, then every value (type, finite, range, list length), converting
degrees to radians. Every error names the file and the dotted key.

The TOML key of a field is ``name + suffix``: a field ``twist`` with ``unit="deg"`` is read from
``twist_deg`` and stored in radians; ``radius`` with ``unit="m"`` from ``radius_m``. Fields whose name
already ends with the unit (``stations_r_over_R``) use ``suffix=""``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from sim.config.toml_tables import MISSING, ConfigError, Table

__all__ = ["ConfigError", "spec", "parse_table", "toml_key"]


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
        Unit of the TOML value (``"deg"``: degrees, stored in rad; see ``sim.config.toml_tables.UNITS``);
        the value is stored in SI.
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


def _read(tb: Table, f: dataclasses.Field) -> Any:
    """The value of spec field ``f`` from table ``tb`` (SI; degrees to radians), its default when absent."""
    meta = f.metadata
    suffix = toml_key(f)[len(f.name):]
    unit = suffix[1:]  # "deg" for twist_deg, "" for blades
    default = f.default if f.default is not dataclasses.MISSING else (
        f.default_factory() if f.default_factory is not dataclasses.MISSING else MISSING)
    bounds = {b: meta[b] for b in ("gt", "ge", "lt", "le")}
    kind = meta["kind"]
    if kind == "str":
        return tb.string(f.name + suffix, default)
    if kind == "int":
        return tb.number(f.name, unit, default, integer=True, **bounds)
    if kind == "float":
        return tb.number(f.name, unit, default, **bounds)
    if kind == "floats":
        return tb.numbers(f.name, unit, default, length=meta["length"], **bounds)
    if kind == "float_or_floats":
        return tb.number_or_numbers(f.name, unit, default, length=meta["length"], **bounds)
    raise AssertionError(kind)


def parse_table(cls, table: Any, path: str | Path, prefix: str):
    """Read the TOML ``table`` at dotted key ``prefix`` of file ``path`` into dataclass ``cls``.

    Nested dataclass fields (declared without :func:`spec`, with a dataclass type) are parsed from
    sub-tables of the same name. ``source`` strings are kept when the dataclass has a ``source`` field.
    Every key is checked first (an unknown key is named with the closest valid one,
    :mod:`sim.config.toml_tables`), then every value; raises :class:`ConfigError` naming the file and key.
    """
    tb = table if isinstance(table, Table) else Table(table, path, prefix)
    fields = dataclasses.fields(cls)
    subs = {f.name: _nested(cls, f) for f in fields}
    tb.check_keys(f.name if subs[f.name] is not None or not f.metadata else toml_key(f) for f in fields)
    values: dict[str, Any] = {}
    for f in fields:
        if subs[f.name] is not None:
            values[f.name] = parse_table(subs[f.name], tb.table(f.name, required=True), path, tb.key(f.name))
        elif not f.metadata:  # plain bookkeeping fields such as `source`
            v = tb.get(f.name, MISSING if f.default is dataclasses.MISSING else None)
            if f.name in tb.t:
                values[f.name] = str(v)
        else:
            v = _read(tb, f)
            if toml_key(f) in tb.t:
                values[f.name] = v
    tb.finish()
    try:
        return cls(**values)
    except ConfigError as e:
        raise ConfigError(f"{path}: [{prefix}] {e}") from None


def _nested(cls, f: dataclasses.Field):
    """The dataclass type of a nested-table field, else None."""
    if dataclasses.is_dataclass(f.type) or (isinstance(f.type, type) and dataclasses.is_dataclass(f.type)):
        return f.type
    return _resolve(cls, f)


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

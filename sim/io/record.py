"""Run records on disk: the time history of every channel with units, and a ``summary.json``.

Formats (all columnar, one column per channel of the frame schema, float64):

- ``.npz``: one array per channel, named by the channel, plus ``__header__``, a JSON string with
  ``format``, ``version``, ``names``, ``units``, ``descriptions`` and free ``meta``. Loads without pickle.
- ``.csv``: a header row ``name [unit]`` and one row per frame, values printed with 17 significant digits
  (so every float64 round-trips bit-exactly, -0.0 and subnormals included; ``nan``/``inf`` as such, a
  NaN's payload bits are not kept).
- ``.parquet``: optional, only where ``pyarrow`` is importable (it comes with rerun-sdk); units in the
  field metadata.

Every file is written atomically (temporary file in the same directory, then ``os.replace``): a crash or
an exception midway leaves either the previous file or none, never a partial one. A run that diverged is
written too: the rows it flew, and the error in the summary.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMATS",
    "Recording",
    "atomic_write_bytes",
    "atomic_open",
    "write_npz",
    "write_csv",
    "write_parquet",
    "read_npz",
    "read_csv",
    "read_parquet",
    "read_record",
    "read_stream",
    "STREAM_FORMAT_ID",
    "make_summary",
    "write_summary",
    "read_summary",
    "write_run",
    "parquet_available",
    "STATUSES",
]

FORMATS = ("npz", "csv", "parquet")
STATUSES = ("completed", "stopped", "interrupted", "failed")
_FORMAT_ID = "helisim-record"
STREAM_FORMAT_ID = "helisim-record-stream"
"""The format id in the schema metadata of a record stream (``history.arrows``, ``sim.io.stream``)."""
_VERSION = 1


@dataclass(frozen=True)
class Recording:
    """A loaded time history: ``data`` (n_frames, n_channels) float64 with ``names`` and ``units``."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    data: np.ndarray
    meta: dict = field(default_factory=dict)
    descriptions: tuple[str, ...] = ()

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return {n: self.data[:, i] for i, n in enumerate(self.names)}

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"no channel {name!r} in the recording") from None

    def unit(self, name: str) -> str:
        return self.units[self.names.index(name)]

    def __len__(self) -> int:
        return self.data.shape[0]


# --------------------------------------------------------------------------------------------------
# atomic writes
# --------------------------------------------------------------------------------------------------
@contextlib.contextmanager
def atomic_open(path, mode: str = "wb", **kwargs):
    """Open a temporary file next to ``path``; on normal exit fsync and ``os.replace`` it onto ``path``.

    On an exception the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, mode, **kwargs) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


# --------------------------------------------------------------------------------------------------
# writers
# --------------------------------------------------------------------------------------------------
def _check_table(names, units, data) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    names, units = tuple(str(n) for n in names), tuple(str(u) for u in units)
    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(names) or len(units) != len(names):
        raise ValueError(
            f"record: data shape {data.shape} does not match {len(names)} names / {len(units)} units"
        )
    if len(set(names)) != len(names):
        raise ValueError("record: duplicate channel names")
    for n in names:
        if not n or n.startswith("__") or any(c in n for c in ',[]\n"/'):
            raise ValueError(f"record: channel name {n!r} is not allowed")
    return names, units, data


def write_npz(path, names, units, data, meta: dict | None = None, descriptions=()) -> Path:
    """Columnar ``.npz`` with a JSON header (see module doc); atomic."""
    names, units, data = _check_table(names, units, data)
    header = {
        "format": _FORMAT_ID,
        "version": _VERSION,
        "names": list(names),
        "units": list(units),
        "descriptions": list(descriptions),
        "meta": _jsonable(meta or {}),
    }
    buf = io.BytesIO()
    arrays = {n: np.ascontiguousarray(data[:, i]) for i, n in enumerate(names)}
    np.savez(buf, __header__=np.array(json.dumps(header, allow_nan=False)), **arrays)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def write_csv(path, names, units, data) -> Path:
    """CSV with a ``name [unit]`` header row, 17 significant digits (bit-exact round trip); atomic."""
    names, units, data = _check_table(names, units, data)
    with atomic_open(path, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(f"{n} [{u}]" for n, u in zip(names, units, strict=True)) + "\n")
        if data.shape[0]:
            np.savetxt(f, data, fmt="%.17g", delimiter=",")
    return Path(path)


def parquet_available() -> bool:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        return False
    return True


def write_parquet(path, names, units, data, meta: dict | None = None) -> Path:
    """Parquet (needs pyarrow): one float64 column per channel, unit in the field metadata; atomic."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names, units, data = _check_table(names, units, data)
    fields = [pa.field(n, pa.float64(), metadata={"unit": u}) for n, u in zip(names, units, strict=True)]
    schema = pa.schema(
        fields,
        metadata={
            "helisim": json.dumps({"format": _FORMAT_ID, "version": _VERSION, "meta": _jsonable(meta or {})})
        },
    )
    table = pa.Table.from_arrays([pa.array(data[:, i]) for i in range(len(names))], schema=schema)
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    atomic_write_bytes(path, buf.getvalue().to_pybytes())
    return Path(path)


# --------------------------------------------------------------------------------------------------
# readers
# --------------------------------------------------------------------------------------------------
def read_npz(path) -> Recording:
    """Load a record written by :func:`write_npz`; ``ValueError`` naming the file if it is not one."""
    path = Path(path)
    with np.load(path, allow_pickle=False) as z:
        if "__header__" not in z.files:
            raise ValueError(f"{path}: not a helisim record (no __header__)")
        header = json.loads(str(z["__header__"]))
        if header.get("format") != _FORMAT_ID:
            raise ValueError(f"{path}: not a helisim record (format {header.get('format')!r})")
        names = tuple(header["names"])
        missing = [n for n in names if n not in z.files]
        if missing:
            raise ValueError(f"{path}: channels missing from the file: {missing}")
        cols = [np.asarray(z[n], dtype=np.float64) for n in names]
    n = len(cols[0]) if cols else 0
    data = np.column_stack(cols) if cols else np.zeros((0, 0))
    data = data.reshape(n, len(names))
    return Recording(
        names, tuple(header["units"]), data, header.get("meta", {}), tuple(header.get("descriptions", ()))
    )


def _parse_header_cell(cell: str, path: Path) -> tuple[str, str]:
    cell = cell.strip()
    if cell.endswith("]") and " [" in cell:
        name, unit = cell[:-1].split(" [", 1)
        return name.strip(), unit.strip()
    if "[" in cell or "]" in cell:
        raise ValueError(f"{path}: bad header cell {cell!r} (expected 'name [unit]')")
    return cell, ""


def read_csv(path) -> Recording:
    """Load a CSV whose header row is ``name [unit]`` (or plain ``name``, unit then empty)."""
    path = Path(path)
    with open(path, encoding="utf-8") as f:
        first = f.readline()
        if not first.strip():
            raise ValueError(f"{path}: empty CSV (no header row)")
        pairs = [_parse_header_cell(c, path) for c in first.rstrip("\n").split(",")]
        names = tuple(p[0] for p in pairs)
        units = tuple(p[1] for p in pairs)
        body = f.read()
    if body.strip():
        try:
            data = np.loadtxt(io.StringIO(body), delimiter=",", dtype=np.float64, ndmin=2)
        except ValueError as e:
            raise ValueError(f"{path}: cannot parse numbers: {e}") from None
    else:
        data = np.zeros((0, len(names)))
    if data.shape[1] != len(names):
        raise ValueError(f"{path}: {data.shape[1]} columns of data but {len(names)} in the header")
    return Recording(names, units, data)


def read_parquet(path) -> Recording:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    names = tuple(table.schema.names)
    units = tuple((f.metadata or {}).get(b"unit", b"").decode() for f in table.schema)
    data = np.column_stack([table.column(n).to_numpy() for n in names]) if names else np.zeros((0, 0))
    meta = json.loads((table.schema.metadata or {}).get(b"helisim", b"{}")).get("meta", {})
    return Recording(
        names, units, np.asarray(data, dtype=np.float64).reshape(table.num_rows, len(names)), meta
    )


def read_stream(path) -> Recording:
    """Load ``history.arrows`` (written by ``sim.io.stream.RecordStream``); a stream cut short (the process
    killed, the disk full) gives the batches before the cut."""
    import pyarrow as pa

    path = Path(path)
    batches = []
    with pa.memory_map(str(path), "r") as src:
        try:
            reader = pa.ipc.open_stream(src)
        except pa.ArrowInvalid as e:
            raise ValueError(f"{path}: not a helisim record stream ({e})") from None
        schema = reader.schema
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):  # a truncated last batch
                break
        info = json.loads((schema.metadata or {}).get(b"helisim", b"{}"))
        if info.get("format") != STREAM_FORMAT_ID:
            raise ValueError(f"{path}: not a helisim record stream (format {info.get('format')!r})")
        names = tuple(schema.names)
        units = tuple((f.metadata or {}).get(b"unit", b"").decode() for f in schema)
        desc = tuple((f.metadata or {}).get(b"description", b"").decode() for f in schema)
        n = sum(b.num_rows for b in batches)
        data = np.empty((n, len(names)))
        r = 0
        for b in batches:
            for i in range(len(names)):
                data[r:r + b.num_rows, i] = b.column(i).to_numpy()
            r += b.num_rows
    meta = dict(info.get("meta", {}))
    meta["decimation"] = info.get("decimation", 1)
    return Recording(names, units, data, meta, desc)



def read_record(path) -> Recording:
    """Load a record by extension (.npz, .csv, .parquet, .arrows: the stream written while flying)."""
    path = Path(path)
    readers = {".npz": read_npz, ".csv": read_csv, ".parquet": read_parquet, ".arrows": read_stream}
    if path.suffix not in readers:
        raise ValueError(f"{path}: unknown record format {path.suffix!r}")
    return readers[path.suffix](path)


# --------------------------------------------------------------------------------------------------
# summary and whole runs
# --------------------------------------------------------------------------------------------------
def _jsonable(x: Any) -> Any:
    """Plain JSON types; non-finite floats become strings ('nan', 'inf') so the file stays strict JSON."""
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if x is None or isinstance(x, (str, int, bool)):
        return x
    return str(x)


def make_summary(
    *,
    scenario: str,
    duration: float,
    frames: int,
    dt: float,
    wall_time: float,
    end_state: dict | None = None,
    events=(),
    error: str | None = None,
    status: str | None = None,
    reason: str | None = None,
    extra: dict | None = None,
) -> dict:
    """The run summary: simulated ``duration`` [s] actually flown, ``frames``, ``wall_time`` [s],
    ``real_time_factor`` (simulated / wall time), ``end_state`` (channel -> value), ``events``
    (list of {"t": s, "event": text}), ``error`` (None, or why the run stopped early), ``status``
    ("completed", "stopped" by a stop condition, "interrupted" by a signal or a stop request, or
    "failed") and ``reason`` (why it ended before its duration: the stop condition, the signal, the
    error; None when completed)."""
    if status is None:
        status = "failed" if error else "completed"
    if status not in STATUSES:
        raise ValueError(f"summary status {status!r} must be one of {', '.join(STATUSES)}")
    s = {
        "scenario": scenario,
        "status": status,
        "duration_s": float(duration),
        "frames": int(frames),
        "dt_s": float(dt),
        "wall_time_s": float(wall_time),
        "real_time_factor": float(duration / wall_time) if wall_time > 0 else None,
        "end_state": dict(end_state or {}),
        "events": list(events),
        "error": error,
        "reason": reason,
    }
    if extra:
        s.update(extra)
    return s


def write_summary(path, summary: dict) -> Path:
    """``summary.json`` (strict JSON, atomic)."""
    text = json.dumps(_jsonable(summary), indent=2, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode("utf-8"))
    return Path(path)


def read_summary(path) -> dict:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def write_run(
    out_dir,
    names,
    units,
    rows,
    summary: dict,
    *,
    formats=("npz", "csv"),
    n_rows: int | None = None,
    decimation: int = 1,
    basename: str = "history",
    descriptions=(),
) -> dict[str, Path]:
    """Write a run: ``history.<fmt>`` for each format and ``summary.json`` in ``out_dir``.

    ``rows`` (n, m) is the preallocated buffer; only the first ``n_rows`` are written (a partial run),
    keeping every ``decimation``-th frame (and always the last one flown, so the end state is on disk).
    The summary is written last, so its presence means the history files are complete. Returns the paths.
    """
    out_dir = Path(out_dir)
    rows = np.asarray(rows, dtype=np.float64)
    n = rows.shape[0] if n_rows is None else int(n_rows)
    if not 0 <= n <= rows.shape[0]:
        raise ValueError(f"write_run: n_rows {n} outside 0..{rows.shape[0]}")
    if decimation < 1:
        raise ValueError("write_run: decimation must be >= 1")
    idx = np.arange(0, n, decimation)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    data = rows[idx]
    paths: dict[str, Path] = {}
    meta = {"scenario": summary.get("scenario"), "decimation": decimation}
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"write_run: unknown format {fmt!r}; one of {FORMATS}")
        p = out_dir / f"{basename}.{fmt}"
        if fmt == "npz":
            write_npz(p, names, units, data, meta=meta, descriptions=descriptions)
        elif fmt == "csv":
            write_csv(p, names, units, data)
        else:
            if not parquet_available():
                raise ValueError("write_run: parquet output needs pyarrow, which is not installed")
            write_parquet(p, names, units, data, meta=meta)
        paths[fmt] = p
    summary = dict(summary)
    summary["files"] = {k: v.name for k, v in paths.items()}
    summary["recorded_frames"] = int(len(idx))
    paths["summary"] = write_summary(out_dir / "summary.json", summary)
    return paths

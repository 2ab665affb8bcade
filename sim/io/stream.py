"""The flight record streamed to disk while it flies: an Arrow IPC stream, one record batch per chunk.

``history.arrows`` holds the same table as ``history.npz`` (one float64 column per channel of the frame
schema, the unit in each field's metadata, the scenario and decimation in the schema's metadata) and is
appended to as the flight goes: a chunk of rows is one record batch, written and flushed to the operating
system at once, so a flight of any length needs memory for one chunk only, and a process killed outright
leaves every chunk written before (:func:`read_stream` reads up to the last whole batch).

Failures to write (a full disk, a directory that went away) never stop the flight: the first one is
reported (:attr:`RecordStream.error`, naming the path and the simulated time); with a ``rescue`` directory
the stream goes on there from the chunk that failed (:attr:`RecordStream.rescued`), else it stops and the
rows that did not reach the disk are counted (:attr:`RecordStream.rows_lost`).
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path

import numpy as np

from sim.io.record import STREAM_FORMAT_ID as _FORMAT_ID
from sim.io.record import STREAM_SUFFIX, read_stream
from sim.io.record import STREAM_VERSION as _VERSION

__all__ = ["RecordStream", "read_stream", "convert_stream", "STREAM_SUFFIX"]


class RecordStream:
    """Append frame rows to ``path`` (Arrow IPC stream format).

    Parameters
    ----------
    path : the file (created, or truncated; its directory must exist)
    names, units, descriptions : the frame schema's channels
    meta : free JSON metadata (scenario name ...)
    decimation : keep the rows whose frame index is a multiple of this (and the last row, at
        :meth:`close`), as ``sim.io.record.write_run`` does

    :meth:`write` takes consecutive rows with the frame index of the first; :meth:`close` the last row
    flown (written if the decimation skipped it).
    """

    def __init__(self, path, names, units, descriptions=(), meta: dict | None = None, decimation: int = 1,
                 rescue=None):
        import pyarrow as pa

        self.path = Path(path)
        self.names = tuple(names)
        self.decimation = int(decimation)
        if self.decimation < 1:
            raise ValueError(f"record stream {self.path}: decimation must be >= 1, got {decimation!r}")
        desc = tuple(descriptions) or ("",) * len(self.names)
        fields = [pa.field(n, pa.float64(), metadata={"unit": u, "description": d})
                  for n, u, d in zip(self.names, units, desc, strict=True)]
        info = {"format": _FORMAT_ID, "version": _VERSION, "decimation": self.decimation, "meta": meta or {}}
        self.schema = pa.schema(fields, metadata={"helisim": json.dumps(info, default=str)})
        self.rows_written = 0
        self.rows_lost = 0
        self.batches = 0
        self.error: str | None = None
        self._last_index = -1
        self._pa = pa
        self._rescue = rescue
        self.rescued: Path | None = None  # where the stream went on after a failure
        self.first_path = self.path
        try:
            self._open(self.path)
        except OSError as e:
            raise OSError(e.errno, f"cannot write the flight record {self.path}: {e.strerror or e}") from e

    def _open(self, path) -> None:
        self._file = open(path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = self._pa.ipc.new_stream(self._file, self.schema)
        self._file.flush()

    def write(self, rows: np.ndarray, first_index: int, t: float | None = None) -> None:
        """Append ``rows`` (m, n_channels), the first being frame ``first_index``; ``t`` [s] the simulated
        time (for the message if the write fails)."""
        m = rows.shape[0]
        if m == 0:
            return
        d = self.decimation
        if d == 1:
            keep = rows
        else:
            start = (-first_index) % d
            keep = rows[start::d]
        if keep.shape[0]:
            last = first_index + start + d * (keep.shape[0] - 1) if d > 1 else first_index + m - 1
            if self._append(keep, t):
                self._last_index = last

    def close(self, last_row: np.ndarray | None = None, last_index: int | None = None) -> None:
        """Write the last row flown if the decimation skipped it, end the stream and close the file."""
        if last_row is not None and last_index is not None and last_index > self._last_index:
            if self._append(np.asarray(last_row, float).reshape(1, -1), None):
                self._last_index = last_index
        if self._file is None:
            return
        if self.error is not None and self.rescued is None:
            try:
                self._file.close()
            except OSError:
                pass
            self._file = None
            return
        try:
            if self.error is None or self.rescued is not None:
                self._writer.close()
                self._file.flush()
                os.fsync(self._file.fileno())
        except OSError as e:
            self._fail(e, None)
        finally:
            try:
                self._file.close()
            except OSError as e:
                self._fail(e, None)
            self._file = None

    def _append(self, rows: np.ndarray, t: float | None) -> bool:
        if self.error is not None and self.rescued is None:
            self.rows_lost += rows.shape[0]
            return False
        pa = self._pa
        batch = pa.RecordBatch.from_arrays([pa.array(rows[:, i]) for i in range(rows.shape[1])],
                                           schema=self.schema)
        try:
            self._writer.write_batch(batch)
            self._file.flush()
        except OSError as e:
            first = self.error is None
            self._fail(e, t)
            if not (first and self._go_on_elsewhere(batch)):
                self.rows_lost += rows.shape[0]
                return False
        self.rows_written += rows.shape[0]
        self.batches += 1
        return True

    def _go_on_elsewhere(self, batch) -> bool:
        """After the first failure: the stream goes on in the rescue directory, from this batch."""
        if self._rescue is None:
            return False
        try:
            self._file.close()
        except OSError:
            pass
        try:
            where = Path(self._rescue()) / self.path.name
            self._open(where)
            self._writer.write_batch(batch)
            self._file.flush()
        except OSError as e:
            self.error += f"; the rescue directory failed too ({e})"
            self._file = None
            return False
        self.rescued = self.path = where
        self.error += f"; the record goes on in {where} (from this chunk)"
        return True

    def _fail(self, e: OSError, t: float | None) -> None:
        if self.error is None:
            when = f" at t = {t:.2f} s" if t is not None else ""
            self.error = f"writing the flight record {self.path} failed{when}: {e.strerror or e}"


def _batches(path):
    """The record batches of a stream, one at a time (read, not memory-mapped: memory stays one batch)."""
    import pyarrow as pa

    with pa.OSFile(str(path), "rb") as src:
        reader = pa.ipc.open_stream(src)
        while True:
            try:
                yield reader.read_next_batch()
            except StopIteration:
                return
            except (pa.ArrowInvalid, OSError):  # a truncated last batch
                return


def convert_stream(path, out_dir, formats, basename: str = "history") -> dict[str, Path]:
    """Write ``out_dir/<basename>.<format>`` (npz, csv, parquet) from the stream at ``path`` in one pass,
    a batch at a time: memory stays about one batch whatever the record's length. Each file is atomic
    (``sim.io.record.atomic_open``) and has the layout ``sim.io.record.write_npz`` / ``write_csv`` /
    ``write_parquet`` give it."""
    import tempfile
    import zipfile

    import pyarrow as pa
    import pyarrow.parquet as pq

    from rotor_db.atomic import atomic_open
    from sim.io.record import _FORMAT_ID as REC_ID
    from sim.io.record import _VERSION as REC_VERSION
    from sim.io.record import FORMATS

    path, out_dir = Path(path), Path(out_dir)
    for fmt in formats:
        if fmt not in FORMATS:
            raise ValueError(f"convert_stream: unknown format {fmt!r}; one of {FORMATS}")
    with pa.OSFile(str(path), "rb") as src:
        schema = pa.ipc.open_stream(src).schema
    info = json.loads((schema.metadata or {}).get(b"helisim", b"{}"))
    names = list(schema.names)
    units = [(f.metadata or {}).get(b"unit", b"").decode() for f in schema]
    desc = [(f.metadata or {}).get(b"description", b"").decode() for f in schema]
    meta = dict(info.get("meta", {}))
    meta["decimation"] = info.get("decimation", 1)
    paths: dict[str, Path] = {}
    out_dir.mkdir(parents=True, exist_ok=True)
    with contextlib.ExitStack() as stack:
        csv_f = pq_w = None
        cols = None
        if "csv" in formats:
            p = out_dir / f"{basename}.csv"
            csv_f = stack.enter_context(atomic_open(p, "w", encoding="utf-8", newline="\n"))
            csv_f.write(",".join(f"{n} [{u}]" for n, u in zip(names, units, strict=True)) + "\n")
            paths["csv"] = p
        if "parquet" in formats:
            p = out_dir / f"{basename}.parquet"
            pq_f = stack.enter_context(atomic_open(p, "wb"))
            fields = [pa.field(n, pa.float64(), metadata={"unit": u})
                      for n, u in zip(names, units, strict=True)]
            psch = pa.schema(fields, metadata={"helisim": json.dumps(
                {"format": REC_ID, "version": REC_VERSION, "meta": meta}, default=str)})
            pq_w = stack.enter_context(pq.ParquetWriter(pq_f, psch))
            paths["parquet"] = p
        if "npz" in formats:  # one raw file per column, zipped as .npy entries at the end
            tmpdir = Path(stack.enter_context(tempfile.TemporaryDirectory(dir=out_dir, prefix=".npz.")))
            cols = [stack.enter_context(open(tmpdir / f"{i}.raw", "wb")) for i in range(len(names))]
        n = 0
        for b in _batches(path):
            arrays = [b.column(i).to_numpy() for i in range(len(names))]
            n += b.num_rows
            if cols is not None:
                for f, a in zip(cols, arrays, strict=True):
                    f.write(np.ascontiguousarray(a, "<f8").tobytes())
            if csv_f is not None and b.num_rows:
                np.savetxt(csv_f, np.column_stack(arrays), fmt="%.17g", delimiter=",")
            if pq_w is not None:
                pq_w.write_table(pa.Table.from_arrays([pa.array(a) for a in arrays], schema=pq_w.schema))
        if cols is not None:
            for f in cols:
                f.close()
            p = out_dir / f"{basename}.npz"
            header = {"format": REC_ID, "version": REC_VERSION, "names": names, "units": units,
                      "descriptions": desc, "meta": meta}
            with atomic_open(p, "wb") as f, zipfile.ZipFile(f, "w", allowZip64=True) as zf:
                with zf.open("__header__.npy", "w") as fh:
                    np.lib.format.write_array(fh, np.array(json.dumps(header, allow_nan=False, default=str)))
                for i, name in enumerate(names):
                    with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                        np.lib.format.write_array_header_1_0(
                            fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)})
                        with open(tmpdir / f"{i}.raw", "rb") as raw:
                            while chunk := raw.read(1 << 20):
                                fh.write(chunk)
            paths["npz"] = p
    return paths


"""The flight record streamed to disk while it flies: an Arrow IPC stream, one record batch per chunk.

``history.arrows`` holds the same table as ``history.npz`` (one float64 column per channel of the frame
schema, the unit in each field's metadata, the scenario and decimation in the schema's metadata) and is
appended to as the flight goes: a chunk of rows is one record batch, written and flushed to the operating
system at once, so a flight of any length needs memory for one chunk only, and a process killed outright
leaves every chunk written before (:func:`read_stream` reads up to the last whole batch).

Failures to write (a full disk, a directory that went away) never stop the flight: the first one is
reported (:attr:`RecordStream.error`, naming the path and the simulated time), the stream stops and the
rows that did not reach the disk are counted (:attr:`RecordStream.rows_lost`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from sim.io.record import Recording

__all__ = ["RecordStream", "read_stream", "STREAM_SUFFIX"]

STREAM_SUFFIX = ".arrows"
_FORMAT_ID = "helisim-record-stream"
_VERSION = 1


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

    def __init__(self, path, names, units, descriptions=(), meta: dict | None = None, decimation: int = 1):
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
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            self._writer = pa.ipc.new_stream(self._file, self.schema)
            self._file.flush()
        except OSError as e:
            raise OSError(e.errno, f"cannot write the flight record {self.path}: {e.strerror or e}") from e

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
        try:
            if self.error is None:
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
        if self.error is not None:
            self.rows_lost += rows.shape[0]
            return False
        pa = self._pa
        try:
            batch = pa.RecordBatch.from_arrays([pa.array(rows[:, i]) for i in range(rows.shape[1])],
                                               schema=self.schema)
            self._writer.write_batch(batch)
            self._file.flush()
        except OSError as e:
            self.rows_lost += rows.shape[0]
            self._fail(e, t)
            return False
        self.rows_written += rows.shape[0]
        self.batches += 1
        return True

    def _fail(self, e: OSError, t: float | None) -> None:
        if self.error is None:
            when = f" at t = {t:.2f} s" if t is not None else ""
            self.error = (f"writing the flight record {self.path} failed{when}: {e.strerror or e}; "
                          f"the rows from there on are not on disk")


def read_stream(path) -> Recording:
    """Load ``history.arrows`` (:class:`RecordStream`); a stream cut short (the process killed, the disk
    full) gives the batches before the cut."""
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
        if info.get("format") != _FORMAT_ID:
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

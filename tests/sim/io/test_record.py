"""Run records: bit-exact round trips with units, atomic writes, partial runs and the summary."""

import json
import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from sim.io.frame import vehicle_schema
from sim.io.record import (
    atomic_open,
    make_summary,
    parquet_available,
    read_csv,
    read_npz,
    read_record,
    read_summary,
    write_csv,
    write_npz,
    write_parquet,
    write_run,
)

SCHEMA = vehicle_schema()


def _rows(n, seed=0):
    rng = np.random.default_rng(seed)
    data = rng.standard_normal((n, len(SCHEMA))) * 10.0 ** rng.integers(-300, 300, size=(n, len(SCHEMA)))
    data[0, 1] = np.nan
    data[1, 2] = np.inf
    data[2, 3] = -np.inf
    data[3, 4] = -0.0
    data[4, 5] = 5e-324  # subnormal
    return data


def _same(a, b):
    # bit-exact, NaN included
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _same_text(a, b):
    """Bit-exact for every number; NaN comes back as NaN (a text format does not keep NaN payloads)."""
    nan = np.isnan(a)
    return a.shape == b.shape and np.array_equal(nan, np.isnan(b)) and a[~nan].tobytes() == b[~nan].tobytes()


@pytest.mark.parametrize("fmt", ["npz", "csv"] + (["parquet"] if parquet_available() else []))
def test_round_trip_is_bit_exact_with_names_and_units(tmp_path, fmt):
    data = _rows(50)
    p = tmp_path / f"h.{fmt}"
    {"npz": write_npz, "csv": write_csv, "parquet": write_parquet}[fmt](p, SCHEMA.names, SCHEMA.units, data)
    rec = read_record(p)
    assert rec.names == SCHEMA.names and rec.units == SCHEMA.units
    assert _same(rec.data, data)
    assert rec.unit("hub_L") == "N m" and _same(rec["alt"], data[:, SCHEMA.index("alt")].copy())


def test_csv_header_is_name_and_unit(tmp_path):
    write_csv(tmp_path / "h.csv", SCHEMA.names, SCHEMA.units, _rows(5))
    header = (tmp_path / "h.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and header[SCHEMA.index("p")] == "p [rad/s]"
    assert header[SCHEMA.index("ax")] == "ax [m/s^2]"


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(
        np.float64,
        hnp.array_shapes(min_dims=2, max_dims=2, min_side=0, max_side=6),
        elements=st.floats(allow_nan=True, allow_infinity=True, width=64),
    )
)
def test_round_trip_property(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("rt")
    names = [f"c{i}" for i in range(data.shape[1])]
    units = ["m"] * data.shape[1]
    if data.shape[1] == 0:
        return
    write_npz(d / "a.npz", names, units, data)
    write_csv(d / "a.csv", names, units, data)
    assert _same(read_npz(d / "a.npz").data, data)
    assert _same_text(read_csv(d / "a.csv").data, data)


def test_atomic_write_failure_leaves_no_partial_file(tmp_path):
    p = tmp_path / "h.csv"
    with pytest.raises(RuntimeError):
        with atomic_open(p, "w") as f:
            f.write("half a file")
            raise RuntimeError("crash midway")
    assert not p.exists()
    assert os.listdir(tmp_path) == []  # the temporary file is gone too
    # an existing file survives a failed rewrite unchanged
    write_csv(p, ["a"], ["m"], np.ones((2, 1)))
    before = p.read_bytes()

    class Boom:
        def __array__(self, *a, **k):
            raise RuntimeError("data source failed")

    with pytest.raises(RuntimeError):
        with atomic_open(p, "w") as f:
            f.write("a [m]\n")
            np.asarray(Boom())
    assert p.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["h.csv"]


def test_writer_failure_midway_through_csv_rows_keeps_old_file(tmp_path, monkeypatch):
    p = tmp_path / "h.csv"
    write_csv(p, ["a"], ["m"], np.ones((2, 1)))
    before = p.read_bytes()

    def failing_savetxt(f, *a, **k):
        f.write("1.0\n")
        raise OSError("disk full")

    monkeypatch.setattr(np, "savetxt", failing_savetxt)
    with pytest.raises(OSError, match="disk full"):
        write_csv(p, ["a"], ["m"], np.zeros((5, 1)))
    assert p.read_bytes() == before and sorted(os.listdir(tmp_path)) == ["h.csv"]


def test_write_run_partial_run_with_error_and_decimation(tmp_path):
    n_alloc, n_flown = 100, 37
    rows = SCHEMA.empty_rows(n_alloc)
    rows[:n_flown] = _rows(n_flown)
    rows[:n_flown, 0] = np.arange(n_flown) * 0.005
    summary = make_summary(
        scenario="hover",
        duration=rows[n_flown - 1, 0],
        frames=n_flown,
        dt=0.005,
        wall_time=0.02,
        end_state={"alt": float("nan"), "u": 1.0},
        events=[{"t": 0.18, "event": "diverged"}],
        error="rotor state not finite at t = 0.18 s",
    )
    paths = write_run(
        tmp_path,
        SCHEMA.names,
        SCHEMA.units,
        rows,
        summary,
        formats=("npz", "csv"),
        n_rows=n_flown,
        decimation=5,
    )
    rec = read_npz(paths["npz"])
    idx = list(range(0, n_flown, 5)) + [n_flown - 1]
    assert _same(rec.data, rows[idx])  # decimated, and the last frame flown is always kept
    assert _same(read_csv(paths["csv"]).data, rows[idx])
    s = read_summary(paths["summary"])
    assert s["status"] == "failed" and s["error"].startswith("rotor state not finite")
    assert s["frames"] == n_flown and s["recorded_frames"] == len(idx)
    assert s["real_time_factor"] == pytest.approx(rows[n_flown - 1, 0] / 0.02)
    assert s["end_state"]["alt"] == "nan"  # strict JSON: non-finite numbers as strings
    assert s["files"] == {"npz": "history.npz", "csv": "history.csv"}
    json.loads(paths["summary"].read_text())  # strict JSON parses
    assert rec.meta["decimation"] == 5


def test_summary_fields_and_validation():
    s = make_summary(scenario="x", duration=10.0, frames=2001, dt=0.005, wall_time=4.0)
    assert s["status"] == "completed" and s["real_time_factor"] == 2.5 and s["error"] is None
    assert set(s) >= {"duration_s", "frames", "wall_time_s", "real_time_factor", "end_state", "events"}
    with pytest.raises(ValueError, match="status"):
        make_summary(scenario="x", duration=1, frames=1, dt=1, wall_time=1, status="exploded")


def test_bad_inputs_are_refused(tmp_path):
    with pytest.raises(ValueError, match="does not match"):
        write_npz(tmp_path / "a.npz", ["a", "b"], ["m", "m"], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="duplicate"):
        write_csv(tmp_path / "a.csv", ["a", "a"], ["m", "m"], np.zeros((3, 2)))
    with pytest.raises(ValueError, match="not allowed"):
        write_csv(tmp_path / "a.csv", ["a,b"], ["m"], np.zeros((3, 1)))
    with pytest.raises(ValueError, match="unknown format"):
        write_run(
            tmp_path,
            ["a"],
            ["m"],
            np.zeros((3, 1)),
            make_summary(scenario="x", duration=1, frames=3, dt=1, wall_time=1),
            formats=("hdf5",),
        )
    np.savez(tmp_path / "plain.npz", a=np.zeros(3))
    with pytest.raises(ValueError, match="plain.npz: not a helisim record"):
        read_npz(tmp_path / "plain.npz")
    (tmp_path / "bad.csv").write_text("a [m],b [s]\n1,2\n3\n")
    with pytest.raises(ValueError, match="bad.csv"):
        read_csv(tmp_path / "bad.csv")


def test_empty_run_still_writes_files(tmp_path):
    paths = write_run(
        tmp_path,
        SCHEMA.names,
        SCHEMA.units,
        SCHEMA.empty_rows(10),
        make_summary(scenario="x", duration=0.0, frames=0, dt=0.005, wall_time=0.001, error="trim failed"),
        n_rows=0,
    )
    assert read_npz(paths["npz"]).data.shape == (0, len(SCHEMA))
    assert read_csv(paths["csv"]).data.shape == (0, len(SCHEMA))
    assert math.isclose(read_summary(paths["summary"])["duration_s"], 0.0)

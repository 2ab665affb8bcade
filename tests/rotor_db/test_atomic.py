"""Atomic writes: the one helper (rotor_db.atomic), and the project's result writers going through it."""

import json
import os
import re
import stat
from pathlib import Path

import numpy as np
import pytest

from rotor_db.atomic import (
    atomic_open,
    atomic_savez,
    atomic_write,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    temporary_files,
)

ROOT = Path(__file__).resolve().parents[2]


def _plain_open_mode(d: Path) -> int:
    p = d / "plain"
    with open(p, "w"):
        pass
    mode = stat.S_IMODE(os.stat(p).st_mode)
    p.unlink()
    return mode


def _mode(p: Path) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


def test_wrappers_round_trip_and_leave_only_the_file(tmp_path):
    d = tmp_path / "new" / "dir"  # parents are created
    atomic_write_bytes(d / "a.bin", b"\x00\x01")
    atomic_write_text(d / "a.txt", "x = 1\n")
    atomic_write_json(d / "a.json", {"a": [1, 2.5]}, indent=1)
    atomic_savez(d / "a.npz", x=np.arange(3.0), name=np.array("s"))
    atomic_write(d / "b.txt", lambda f: f.write(b"cb"))
    with atomic_open(d / "c.csv", "w", encoding="utf-8", newline="\n") as f:
        f.write("t [s]\n0\n")
    assert (d / "a.bin").read_bytes() == b"\x00\x01"
    assert (d / "a.txt").read_text() == "x = 1\n"
    assert json.loads((d / "a.json").read_text()) == {"a": [1, 2.5]}
    assert (d / "a.json").read_text().endswith("}\n")
    with np.load(d / "a.npz") as z:
        assert z["x"].tolist() == [0.0, 1.0, 2.0] and str(z["name"]) == "s"
    assert (d / "b.txt").read_bytes() == b"cb" and (d / "c.csv").read_text() == "t [s]\n0\n"
    assert sorted(p.name for p in d.iterdir()) == ["a.bin", "a.json", "a.npz", "a.txt", "b.txt", "c.csv"]


def test_failure_midway_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    p = tmp_path / "r.json"
    atomic_write_json(p, {"v": 1})
    before = p.read_bytes()

    def half_then_die(f):
        f.write(b'{"v": ')
        raise KeyboardInterrupt  # Ctrl-C midway is a BaseException: cleaned up too

    with pytest.raises(KeyboardInterrupt):
        atomic_write(p, half_then_die)
    with pytest.raises(TypeError):
        atomic_write_json(p, {"v": object()})  # not serialisable: nothing written
    assert p.read_bytes() == before
    assert [q.name for q in tmp_path.iterdir()] == ["r.json"]
    with pytest.raises(ValueError, match="mode 'a'"):
        with atomic_open(p, "a"):
            pass


def test_data_are_fsynced_before_the_rename(tmp_path, monkeypatch):
    """A full disk shows up at fsync: the write fails and the destination is untouched."""
    p = tmp_path / "x.npz"
    atomic_savez(p, a=np.zeros(2))
    before = p.read_bytes()

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError, match="No space left"):
        atomic_savez(p, a=np.ones(2))
    monkeypatch.undo()
    assert p.read_bytes() == before and [q.name for q in tmp_path.iterdir()] == ["x.npz"]


def test_new_files_get_the_permissions_of_open_and_replaced_files_keep_theirs(tmp_path):
    p = tmp_path / "s.txt"
    atomic_write_text(p, "a")
    assert _mode(p) == _plain_open_mode(tmp_path)
    os.chmod(p, 0o640)
    atomic_write_text(p, "b")
    assert _mode(p) == 0o640 and p.read_text() == "b"


def test_temporary_files_finds_what_a_killed_writer_left(tmp_path):
    left = tmp_path / ".abc.npz.k3j2.tmp"
    left.write_bytes(b"half")
    (tmp_path / "abc.npz").write_bytes(b"whole")
    assert temporary_files(tmp_path, "*.npz") == [left]
    assert temporary_files(tmp_path, "*.json") == []


# --------------------------------------------------------------------------------------------------
# every result writer goes through the helper
# --------------------------------------------------------------------------------------------------
class _RotorRun:
    """The arrays of a short isolated-rotor run (sim.rotor.aeroelastic RunResult), 4 blades."""

    def __init__(self, n=3):
        self.t = np.arange(n) * 0.01
        self.psi = self.t * 44.4
        self.hub = self.hub_aero = np.zeros((n, 6))
        self.root = np.zeros((n, 4, 6))
        self.tip = np.zeros((n, 4, 3))
        self.lam = np.zeros((n, 3))
        self.inputs = np.zeros((n, 20))

    def __len__(self):
        return len(self.t)


def _writers(tmp_path):
    """(name, write into directory d) of the result writers of each layer."""
    from sim.commands.rotor_run import write_history
    from sim.io.record import write_npz, write_summary
    from tools.jobcache import JobCache

    def rotor_run(d):
        write_history(_RotorRun(), 4, d, "run", {"scenario": "x"})

    def record(d):
        write_npz(d / "h.npz", ["t"], ["s"], np.zeros((2, 1)))
        write_summary(d / "summary.json", {"status": "completed"})

    def jobcache(d):
        JobCache(d).save("0" * 64, {"x": np.zeros(2), "n": 1})

    return {"rotor_run": rotor_run, "record": record, "jobcache": jobcache}


@pytest.mark.parametrize("name", ["rotor_run", "record", "jobcache"])
def test_result_writers_fsync_and_set_plain_permissions(tmp_path, monkeypatch, name):
    """Regression: each writer had its own copy of the atomic write (some without fsync, all leaving
    files readable by the owner only)."""
    write = _writers(tmp_path)[name]
    d = tmp_path / name
    d.mkdir()
    calls = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real_fsync(fd))[1])
    write(d)
    monkeypatch.undo()
    files = [p for p in d.iterdir() if p.is_file()]
    assert files and len(calls) >= 2 * len(files)  # each file, and its directory after the rename
    want = _plain_open_mode(tmp_path)
    assert {p.name: _mode(p) for p in files} == {p.name: want for p in files}


def test_the_database_file_is_fsynced_with_plain_permissions(tmp_path, monkeypatch, db):
    calls = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real_fsync(fd))[1])
    p = db.save(tmp_path / "rotor.npz")
    monkeypatch.undo()
    assert len(calls) == 2 and _mode(p) == _plain_open_mode(tmp_path)


_WRITE_PRIMITIVES = re.compile(r"\b(tempfile\.mkstemp|os\.replace|os\.rename)\(")
# files that rename what a library streamed itself (the Rerun SDK writes the .rrd; the sink renames the
# finished .partial file), not a file this project writes
_STREAMED = {"sim/io/telemetry.py"}
# the fan plot of the blade modes: the code of sim/rotor/aeroelastic/*.py is in the full model's version
# key (sim.rotor.model_version), so changing it makes the shipped database stale until it is re-stamped
# (helisim db restamp)
_VERSION_KEYED = {"sim/rotor/aeroelastic/modes.py"}


# the project's own packages (pyproject's setuptools include): a build/ tree or a virtual environment
# beside them holds copies and other people's code
_PACKAGES = ("sim", "rotor_db", "tools", "scenarios")


def _project_sources():
    for pkg in _PACKAGES:
        yield from sorted((ROOT / pkg).glob("**/*.py"))


def test_one_atomic_write_implementation():
    """No module but rotor_db/atomic.py builds its own temporary-file-and-rename write."""
    own = []
    for p in _project_sources():
        rel = p.relative_to(ROOT).as_posix()
        skip = {"rotor_db/atomic.py"} | _STREAMED | _VERSION_KEYED
        if rel in skip:
            continue
        if _WRITE_PRIMITIVES.search(p.read_text(encoding="utf-8")):
            own.append(rel)
    assert own == [], f"write through rotor_db.atomic instead: {own}"


_IMPORTED_ELSEWHERE = re.compile(
    r"^\s*from\s+(?!rotor_db\.atomic\b)([\w.]+)\s+import\s+[^\n]*\batomic_(open|write\w*|savez)\b", re.M
)


def test_the_atomic_writers_are_imported_from_rotor_db_atomic():
    """Regression: modules took the helper from a module that happened to import it (sim.io.record),
    which hides where it lives and invites a copy there."""
    bad = []
    for p in [*_project_sources(), *sorted((ROOT / "tests").glob("**/*.py"))]:
        rel = p.relative_to(ROOT).as_posix()
        for m in _IMPORTED_ELSEWHERE.finditer(p.read_text(encoding="utf-8")):
            bad.append(f"{rel}: from {m.group(1)}")
    assert bad == [], f"import the atomic writers from rotor_db.atomic: {bad}"

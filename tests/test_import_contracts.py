"""The layers of the code: the import-linter contracts of pyproject.toml hold, and each one breaks on a
deliberate violation in a temporary copy of the code; sim.core calls no I/O function either."""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sim", "rotor_db", "tools")
_RUN = ("import sys; from importlinter.cli import lint_imports; "
        "sys.exit(lint_imports(no_cache=True, no_logo=True))")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(root)}
    return subprocess.run([sys.executable, "-c", _RUN], cwd=root, env=env, capture_output=True, text=True,
                          timeout=600)


def _contract_names() -> list[str]:
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return [c["name"] for c in cfg["tool"]["importlinter"]["contracts"]]


def _status(out: str, name: str) -> str:
    """KEPT or BROKEN of contract ``name`` in the report (which may wrap long names)."""
    flat = re.sub(r"\s+", " ", out)
    m = re.search(re.escape(name) + r" (KEPT|BROKEN)", flat)
    assert m, f"contract {name!r} not in the report:\n{out}"
    return m.group(1)


def test_the_contracts_hold():
    r = _lint(ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
    for name in _contract_names():
        assert _status(r.stdout, name) == "KEPT"


@pytest.fixture(scope="module")
def violated(tmp_path_factory):
    """A copy of the packages with one violation of every contract; the lint report of it."""
    root = tmp_path_factory.mktemp("layers")
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("*.npz", "*.png", "*.json",
                                                                                "__pycache__", "figures"))
    shutil.copy2(ROOT / "pyproject.toml", root / "pyproject.toml")

    def append(rel, line):
        p = root / rel
        p.write_text(p.read_text() + "\n" + line + "\n")

    append("rotor_db/store.py", "import sim.loop  # deliberate: rotor_db -> sim")
    append("sim/core/wind.py", "import json  # deliberate: I/O in sim.core")
    append("sim/core/flight.py", "from sim.io import record  # deliberate: sim.core -> sim.io")
    append("sim/trim/__init__.py", "from sim.commands import trim as _cmd  # deliberate: library -> command")
    append("sim/pilot.py", "import sim.gains  # deliberate: the loop's pilot model -> the gain design")
    return _lint(root)


@pytest.mark.parametrize("index", range(6))
def test_each_contract_breaks_on_a_violation(violated, index):
    names = _contract_names()
    assert len(names) == 6
    assert violated.returncode == 1, violated.stdout
    assert _status(violated.stdout, names[index]) == "BROKEN", violated.stdout


def test_the_violations_are_named(violated):
    out = re.sub(r"\s+", " ", violated.stdout)
    assert "rotor_db.store -> sim.loop" in out
    assert "sim.core.wind -> json" in out
    assert "sim.trim -> sim.commands.trim" in out
    assert ".pilot -> .gains" in out or "sim.pilot -> sim.gains" in out


_IO_CALLS = {"open", "print", "input"}
_IO_ATTRS = {"read_text", "write_text", "read_bytes", "write_bytes", "savez", "savez_compressed", "savetxt",
             "loadtxt", "load", "save", "tofile", "fromfile"}


def test_sim_core_calls_no_io_function():
    """What an import contract cannot see: builtins (open, print) and numpy / pathlib file methods."""
    found = []
    for f in sorted((ROOT / "sim" / "core").glob("*.py")):
        for node in ast.walk(ast.parse(f.read_text())):
            if not isinstance(node, ast.Call):
                continue
            fn = node.func
            if isinstance(fn, ast.Name) and fn.id in _IO_CALLS:
                found.append(f"{f.name}:{node.lineno} {fn.id}()")
            elif isinstance(fn, ast.Attribute) and fn.attr in _IO_ATTRS:
                found.append(f"{f.name}:{node.lineno} .{fn.attr}()")
    assert not found, found

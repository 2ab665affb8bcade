"""rotor_db is pure mathematics: it imports nothing from ``sim`` (tools -> sim -> rotor_db)."""

import ast
from pathlib import Path

import rotor_db


def test_rotor_db_imports_nothing_from_sim():
    root = Path(rotor_db.__file__).parent
    offenders = []
    for f in root.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{f.name}: {n}" for n in names if n == "sim" or n.startswith("sim.")]
    assert not offenders, offenders


def test_kernels_use_the_project_njit():
    root = Path(rotor_db.__file__).parent
    for f in root.rglob("*.py"):
        src = f.read_text()
        assert "numba.njit(" not in src or f.name == "jit.py", f.name
        assert "@numba.jit" not in src and "@jit(" not in src, f.name

"""Every kernel of rotor_db uses the project's one numba configuration (rotor_db.jit.njit).

(That rotor_db imports nothing of sim is an import-linter contract: tests/test_import_contracts.py.)"""

from pathlib import Path

import rotor_db


def test_kernels_use_the_project_njit():
    root = Path(rotor_db.__file__).parent
    for f in root.rglob("*.py"):
        src = f.read_text()
        assert "numba.njit(" not in src or f.name == "jit.py", f.name
        assert "@numba.jit" not in src and "@jit(" not in src, f.name

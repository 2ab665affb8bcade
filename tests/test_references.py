"""Code, docs, tests and data point users only to what they have: the repository's own files and
published sources.

Regression: docstrings, comments and messages pointed to design and reference notes that are not in the
repository (DESIGN.md, ecosystem.md, rotor-models.md, bo105.md ...) and to the source papers by their
file numbers ("seed 000").
"""

import os
import re
from pathlib import Path

from tests import work_items

ROOT = Path(__file__).resolve().parents[1]
TEXT = {".py", ".md", ".toml", ".txt", ".cfg", ".ini", ".json", ".sh", ".yml", ".yaml"}
SKIP_DIRS = {".git", ".venv", ".venv-ci", "venv", "build", "dist", "__pycache__", ".pytest_cache",
             ".hypothesis", ".ruff_cache", ".numba_cache", "runs", "out"}
UNSHIPPED = re.compile(work_items.UNSHIPPED, re.IGNORECASE)
# Text that stays until the artefact it keys is rebuilt: the results a command wrote (they change when
# the command runs again: helisim validate-db, build-db, then helisim report, which renders the validation
# results into docs/validation.md), and a source string hashed into the rotor configuration the shipped
# database was built for (sim.rotor.rom.rotor_config_hash).
UNTIL_REBUILT = {
    "rotor_db/data/bo105_default.npz.validation.json": ("(seed 000)", "(rotor-models.md 6.4)"),
    "rotor_db/data/bo105_default.report.json": ("(rotor-models.md 6.4 asks <= 5%)",),
    "docs/validation.md": ("only points with gamma^2 >= 0.8 (rotor-models.md 6.4) |",),
    "sim/config/bo105.toml": ('source = "Padfield / Bhat & Ganguli (seed 002): blade pitch ranges"',),
    # the pattern's own tests
    "tests/sim/test_cli.py": ('"seed 000\'s manoeuvre"', '"see reference/ecosystem.md"'),
}
THIS = {Path(__file__).resolve(), Path(work_items.__file__).resolve()}  # the pattern and its use


def _files():
    for d, dirs, names in os.walk(ROOT):
        dirs[:] = sorted(x for x in dirs if x not in SKIP_DIRS and not x.endswith(".egg-info"))
        for name in sorted(names):
            p = Path(d) / name
            rel = p.relative_to(ROOT).as_posix()
            if (p.suffix in TEXT or rel == ".ci/run") and p.resolve() not in THIS:
                yield rel, p


def test_nothing_points_to_files_users_do_not_have():
    found = []
    for rel, p in _files():
        for n, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if UNSHIPPED.search(line) and not any(ok in line for ok in UNTIL_REBUILT.get(rel, ())):
                found.append(f"{rel}:{n}: {line.strip()[:100]}")
    assert not found, "point to docs/ or the published source instead:\n" + "\n".join(found)


def test_the_docs_pages_pointed_to_exist():
    """Every ``docs/<page>.md`` named in code, docs and tests is in the repository."""
    missing = set()
    for rel, p in _files():
        text = p.read_text(encoding="utf-8", errors="replace")
        for page in re.findall(r"\bdocs/([A-Za-z0-9_\-]+\.md)", text):
            if not (ROOT / "docs" / page).is_file():
                missing.add(f"{rel}: docs/{page}")
    assert not missing, sorted(missing)

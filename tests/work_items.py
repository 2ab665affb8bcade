"""What users must not read: references to the project's internal work items.

Texts users read (README, docs, scenario files, CLI help, JSON keys and messages) name the criterion, the
command and the source. They never name an issue or work session ("issue 5", "session 9"), the project's
internal numbering of its source papers ("seed 000": cite the paper) or planning files that are not in
the repository (DESIGN.md, reference/...).
"""

from __future__ import annotations

import re

UNSHIPPED = (
    r"\b(?:DESIGN|BRIEF|ecosystem|rotor-models|bo105|style)\.md\b"
    r"|\.\./shared|/work/shared|\breference/|\bseeds?/"
    r"|\bseeds? ?\d{3}\b|\b\d{3}_[0-9a-f]{16}\b"
)
"""Files users do not have: the planning and reference notes, and the source papers by their internal
number ("seed 000") or file name (``tests/test_references.py`` checks every file of the repository)."""

# Text that stays until the artefact it keys is rebuilt: a source string hashed into the rotor
# configuration the shipped database was built for (sim.rotor.rom.rotor_config_hash).
UNTIL_REBUILT = {
    "sim/config/bo105.toml": ('source = "Padfield / Bhat & Ganguli (seed 002): blade pitch ranges"',),
    # the pattern's own tests
    "tests/sim/test_cli.py": ('"seed 000\'s manoeuvre"', '"see reference/ecosystem.md"'),
}

WORK_ITEM = re.compile(r"\bissues? ?#?\d+|\bsessions?\b|\bwork items?\b|" + UNSHIPPED, re.IGNORECASE)


def work_items(text: str, rel: str = "") -> list[str]:
    """The lines of ``text`` that name a work item (empty when clean); ``rel``: the repo-relative path of
    the file, whose lines in :data:`UNTIL_REBUILT` are let through."""
    ok = UNTIL_REBUILT.get(rel, ())
    return [line.strip() for line in text.splitlines()
            if WORK_ITEM.search(line) and not any(k in line for k in ok)]

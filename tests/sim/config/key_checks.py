"""What a message about a misspelt key must name (shared by the helper's tests and the loaders' tests)."""

import difflib
import re

from hypothesis import strategies as st


def ratio(a, b):
    """difflib's ratio both ways (what closest_key ranks by), computed here on its own."""
    return max(difflib.SequenceMatcher(None, a, b).ratio(), difflib.SequenceMatcher(None, b, a).ratio())


def check_names_a_valid_key(problem: str, typo: str, meant: str, valid=None):
    """The message part after the key path names valid keys: the one meant or one at least as close
    (difflib), the same quantity in its unit, or, for a key too short to match, the list with the one
    meant."""
    if problem.startswith("unknown key; did you mean "):
        near = problem[len("unknown key; did you mean "):-1]
        assert ratio(typo, near) >= ratio(typo, meant) - 1e-12, problem
        assert valid is None or near in valid
    elif problem.startswith("wrong unit: this quantity is given as "):
        named = re.findall(r"'([^']+)'", problem)
        assert named and (valid is None or set(named) <= set(valid)), problem
    else:
        m = re.fullmatch(r"unknown key \(allowed here: (.*)\)", problem)
        assert m and meant in m.group(1).split(", "), problem
        assert ratio(typo, meant) < 0.6  # difflib's cutoff: too different to be offered


def one_edit(key: str, data) -> str:
    """``key`` with one character deleted, inserted ('q') or two neighbours swapped."""
    i = data.draw(st.integers(0, len(key) - 1))
    edit = data.draw(st.sampled_from(("delete", "insert", "swap")))
    if edit == "delete":
        return key[:i] + key[i + 1 :]
    if edit == "insert":
        return key[:i] + "q" + key[i:]
    j = min(i + 1, len(key) - 1)
    return key[:i] + key[j] + key[i] + key[j + 1 :] if j > i else key[:-2] + key[-1] + key[-2]

"""Every TOML loader (scenario, aircraft, database build config, rotor-run scenario, design study, flight
campaign) names a misspelt key as unknown, with the closest valid key, before any key it lacks because of it, and every
message starts with the file and the key path.

Regression: ``duraton_s = 30.0`` in a scenario gave "duration_s: missing key", and each loader had its
own validator (now all go through sim.config.toml_tables).
"""

import math
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from tests.sim.config.key_checks import check_names_a_valid_key as _check_names_a_valid_key
from tests.sim.config.key_checks import one_edit as _one_edit

ROOT = Path(__file__).resolve().parents[3]


def _scenario(text, path):
    from sim.scenario import parse_scenario

    parse_scenario(tomllib.loads(text), path)


def _aircraft(text, path):
    from sim.config.aircraft import load_aircraft

    path.write_text(text)
    load_aircraft(path)


def _build_config(text, path):
    from tools.buildplan import build_config_from_raw

    build_config_from_raw(tomllib.loads(text), path)


def _rotor_run(text, path):
    from sim.commands.rotor_run import load_scenario

    path.write_text(text)
    load_scenario(path)


def _design_study(text, path):
    from tools.design_study import load_study

    path.write_text(text)
    load_study(path)


def _campaign(text, path):
    from sim.campaign import load_campaign

    # the shipped campaign names its base scenario relative to its own directory
    path.write_text(re.sub(r'^("?scenario"?\s*=\s*")\.\./', lambda m: f"{m.group(1)}{ROOT / 'scenarios'}/", text,
                           flags=re.M))
    load_campaign(path)


LOADERS = {
    "scenario": (_scenario, ROOT / "scenarios" / "hover.toml", ("duration_s = 30.0", "duraton_s = 30.0"),
                 "duraton_s: unknown key; did you mean duration_s?"),
    "aircraft": (_aircraft, ROOT / "sim" / "config" / "bo105.toml", ("radius_m = 4.91", "radus_m = 4.91"),
                 "main_rotor.radus_m: unknown key; did you mean radius_m?"),
    "build config": (_build_config, ROOT / "rotor_db" / "data" / "bo105_ci.toml", ("mu_z = [", "mu_zz = ["),
                     "plan.mu_zz: unknown key; did you mean mu_z?"),
    "rotor-run": (_rotor_run, ROOT / "scenarios" / "rotor" / "hover_collective_step.toml",
                  ("duration_s = 1.0", "duraton_s = 1.0"),
                  "run.duraton_s: unknown key; did you mean duration_s?"),
    "design study": (_design_study, ROOT / "scenarios" / "design" / "bo105_vibration.toml",
                     ("max_stages = 4", "max_stage = 4"),
                     "study.max_stage: unknown key; did you mean max_stages?"),
    "campaign": (_campaign, ROOT / "scenarios" / "campaigns" / "weight_cg.toml",
                 ("duration_s = 12.0", "duraton_s = 12.0"),
                 "duraton_s: unknown key; did you mean duration_s?"),
}


@pytest.mark.parametrize("loader", list(LOADERS))
def test_a_misspelt_required_key_is_named_as_unknown_with_the_one_meant(loader, tmp_path):
    load, src, (old, new), message = LOADERS[loader]
    text = src.read_text()
    assert old in text
    path = tmp_path / src.name
    with pytest.raises(ValueError) as e:
        load(text.replace(old, new, 1), path)
    assert str(e.value) == f"{path}: {message}", str(e.value)


def _keys_of(doc, prefix=""):
    """(dotted path, container, key) of every key of a TOML document."""
    for k, v in doc.items():
        yield (f"{prefix}.{k}" if prefix else k), doc, k
        if isinstance(v, dict):
            yield from _keys_of(v, f"{prefix}.{k}" if prefix else k)
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for i, x in enumerate(v):
                yield from _keys_of(x, f"{prefix}.{k}[{i}]" if prefix else f"{k}[{i}]")


def _shipped(loader):
    load, src, _, _ = LOADERS[loader]
    doc = tomllib.loads(src.read_text())
    return load, src, doc, len(list(_keys_of(doc)))


def _dump(doc) -> str:
    """A TOML text of a document of tables, arrays of tables and plain values (what the shipped files use)."""
    import json

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, list):
            return "[" + ", ".join(val(x) for x in v) + "]"
        return json.dumps(v)

    out = []

    def emit(d, name):
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)
                 and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        out.extend(f"{json.dumps(k)} = {val(v)}" for k, v in plain.items())
        for k, v in d.items():
            sub = f"{name}.{json.dumps(k)}" if name else json.dumps(k)
            if isinstance(v, dict):
                out.append(f"[{sub}]")
                emit(v, sub)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for x in v:
                    out.append(f"[[{sub}]]")
                    emit(x, sub)

    emit(doc, "")
    return "\n".join(out) + "\n"


@pytest.mark.parametrize("loader", list(LOADERS))
@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_any_misspelt_key_of_a_shipped_file_is_named_with_a_valid_key(loader, data, tmp_path_factory):
    """Misspell any key of the shipped file: the error names the misspelt key (its whole path) and a
    valid key at least as close as the one meant, whatever other keys the file lacks because of it."""
    load, src, doc, n = _shipped(loader)
    where, table, key = list(_keys_of(doc))[data.draw(st.integers(0, n - 1))]
    typo = _one_edit(key, data)
    assume(typo and typo not in table and not typo.startswith(("min", "max")))
    table[typo] = table.pop(key)
    path = tmp_path_factory.mktemp("t") / src.name
    with pytest.raises(ValueError) as e:
        load(_dump(doc), path)
    msg = str(e.value)
    head = f"{path}: {where[: len(where) - len(key)] + typo}: "
    assert msg.startswith(head), msg
    _check_names_a_valid_key(msg[len(head):], typo, key)

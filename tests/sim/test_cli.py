"""The ``helisim`` console entry point in a fresh interpreter (as the installed script runs it)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sim.cli import VERBS
from tests.work_items import work_items

ROOT = Path(__file__).resolve().parents[2]


def _run(*argv):
    code = "import sys; from sim.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *argv], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)


def test_entry_point_lists_every_verb():
    r = _run("--help")
    assert r.returncode == 0, r.stderr
    for verb in ("fly", "trim", "rotor-trim", "modes", "build-db", "bench", "linearize", "trim-sweep"):
        assert verb in r.stdout


def test_entry_point_runs_a_verb_with_json():
    r = _run("modes", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["omega_rad_s"] == 44.4 and {m["kind"] for m in d["modes"]} == {"flap", "lag", "torsion"}


def test_user_errors_are_reported_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("schema_version = 1\nname = [")
    r = _run("modes", "--config", str(bad))
    assert r.returncode == 2
    assert "not valid TOML" in r.stderr and "Traceback" not in r.stderr


def _help_of(verb, *action):
    from sim.cli import main

    with pytest.raises(SystemExit) as e:
        main([verb, *action, "--help"])
    return e.value.code


@pytest.mark.parametrize("verb", sorted(VERBS))
def test_every_verb_has_help_without_work_items(verb, capsys):
    """``helisim VERB --help`` exits 0 with a usage line and names no internal work item."""
    assert _help_of(verb) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: helisim {verb}"), out[:200]
    assert not work_items(out), work_items(out)
    if verb == "db":
        for action in ("inspect", "restamp"):
            assert _help_of(verb, action) == 0
            out = capsys.readouterr().out
            assert f"usage: helisim db {action}" in out and not work_items(out)


TOOL_COMMANDS = (
    "tools.bench_aero", "tools.bench_airframe", "tools.bench_mavlink_pacing", "tools.bench_rotor",
    "tools.bench_rotor_db", "tools.bench_telemetry", "tools.db_slice", "tools.density_check",
    "tools.excitation_check", "tools.flight_records", "tools.profile_rom_frame", "tools.realtime_mavlink",
    "sim.gains",
)


def test_tool_commands_have_help_without_work_items():
    """The documented ``python -m ...`` commands print their help and name no internal work item."""
    for mod in TOOL_COMMANDS:
        r = subprocess.run([sys.executable, "-m", mod, "--help"], cwd=ROOT, capture_output=True, text=True,
                           timeout=120)
        assert r.returncode == 0, (mod, r.stderr[-2000:])
        assert r.stdout.startswith("usage:"), (mod, r.stdout[:200])
        assert not work_items(r.stdout), (mod, work_items(r.stdout))


def test_work_item_pattern():
    for text in ("issue 5 acceptance", "Issue 9", "the ninth session", "seed 000's manoeuvre",
                 "rotor-models.md 6.4", "see reference/ecosystem.md"):
        assert work_items(text), text
    for text in ("start_new_session=True", "Gori et al. (2014)", "turbulence_seed = 0", "the issue of noise"):
        assert not work_items(text), text


def test_saved_json_is_what_json_prints(tmp_path):
    out = tmp_path / "modes.json"
    r = _run("modes", "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads(out.read_text()) == json.loads(r.stdout)
    assert out.read_text() == r.stdout  # sorted keys, the same bytes
    bad = _run("modes", "--out", str(tmp_path / "modes.txt"))
    assert bad.returncode == 2 and "--out" in bad.stderr and "FILE.json" in bad.stderr

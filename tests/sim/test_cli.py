"""The ``helisim`` console entry point in a fresh interpreter (as the installed script runs it)."""

import json
import subprocess
import sys
from pathlib import Path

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


def _verbs():
    from sim.cli import VERBS

    return sorted(VERBS)


def test_every_command_has_help():
    """`helisim COMMAND --help` for every verb (and every `db` action): exit 0, a usage line, the options."""
    for verb in _verbs():
        r = _run(verb, "--help")
        assert r.returncode == 0, (verb, r.stderr)
        assert r.stdout.startswith(f"usage: helisim {verb}"), (verb, r.stdout[:200])
        assert "-h, --help" in r.stdout and "Traceback" not in r.stderr, verb
    for action in ("inspect", "restamp"):
        r = _run("db", action, "--help")
        assert r.returncode == 0 and f"usage: helisim db {action}" in r.stdout, (action, r.stderr)


def test_saved_json_is_what_json_prints(tmp_path):
    out = tmp_path / "modes.json"
    r = _run("modes", "--json", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert json.loads(out.read_text()) == json.loads(r.stdout)
    assert out.read_text() == r.stdout  # sorted keys, the same bytes
    bad = _run("modes", "--out", str(tmp_path / "modes.txt"))
    assert bad.returncode == 2 and "--out" in bad.stderr and "FILE.json" in bad.stderr

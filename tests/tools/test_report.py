"""``helisim report`` (tools/report.py): rendered from the committed results only, deterministic, and
``--check`` fails, naming what differs, when a result changes and the report is not rendered again."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tools import report as R

ROOT = Path(__file__).resolve().parents[2]


def _cli(*argv, cwd=ROOT):
    code = "import sys; from sim.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *argv], cwd=cwd, capture_output=True, text=True,
                          timeout=600, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": "/tmp",
                                            "MPLBACKEND": "Agg"})


@pytest.fixture
def checkout(tmp_path):
    """A copy of what the report reads and writes: every section's inputs, the report, its figures and
    README.md."""
    rels = {rel for s in R.load_sections() for rel, _ in s.inputs.values()}
    rels |= {R.DEFAULT_OUT, R.DEFAULT_README}
    for rel in sorted(rels):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, tmp_path / rel)
    shutil.copytree(ROOT / "docs" / "figures", tmp_path / "docs" / "figures")
    return tmp_path


def test_the_committed_report_is_up_to_date():
    r = _cli("report", "--check")
    assert r.returncode == 0, r.stderr
    assert "up to date" in r.stdout


def test_a_changed_result_fails_the_check_until_the_report_is_rendered_again(checkout):
    assert _cli("report", "--check", "--root", str(checkout)).returncode == 0
    val = checkout / "rotor_db/data/bo105_default.npz.validation.json"
    doc = json.loads(val.read_text())
    doc["heldout"]["J_ave"] = 12.5  # a table value and a headline
    doc["trim"]["per_speed"][3]["rom"]["theta0"] += 0.5  # plotted
    val.write_text(json.dumps(doc, indent=1))
    r = _cli("report", "--check", "--root", str(checkout))
    assert r.returncode == 1
    err = r.stderr
    assert "docs/validation.md: differs from a fresh rendering (line " in err, err
    assert "docs/figures/rotor-database-validation-trim.png: stale" in err, err
    assert "README.md: the headline block differs" in err, err
    assert "docs/figures/benchmarks-frames.png" not in err  # its data did not change
    before = {p.name: p.read_bytes() for p in (checkout / "docs/figures").glob("*.png")}
    w = _cli("report", "--root", str(checkout))
    assert w.returncode == 0, w.stderr
    assert "rotor-database-validation-trim.png" in w.stdout and "benchmarks-frames.png" not in w.stdout
    after = {p.name: p.read_bytes() for p in (checkout / "docs/figures").glob("*.png")}
    changed = sorted(n for n in after if after[n] != before.get(n))
    assert changed == ["rotor-database-validation-trim.png"]  # unchanged figures are not rewritten
    assert "| held-out conditions | 6 | 12.5 |" in (checkout / "docs/validation.md").read_text()
    assert "| 12.5 |" in (checkout / "README.md").read_text()
    assert _cli("report", "--check", "--root", str(checkout)).returncode == 0


def test_rendering_is_deterministic(checkout):
    a = R.render_report(checkout)
    b = R.render_report(checkout)
    assert a.markdown == b.markdown and a.headline == b.headline
    assert [(f.path, f.digest) for f in a.figures] == [(f.path, f.digest) for f in b.figures]
    png1 = R._figure_png(a.figures[0])
    png2 = R._figure_png(b.figures[0])
    assert png1 == png2
    meta = R.png_text(png1)
    assert meta[R.DIGEST_KEY] == a.figures[0].digest
    assert "Software" not in meta and not any("date" in k.lower() or "time" in k.lower() for k in meta)


def _draw_a(data):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    fig.subplots().plot(data["values"], "o-")
    return fig


def _draw_b(data):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3, 2))
    fig.subplots().plot(data["values"], "s--")
    return fig


def _one_figure_section(draw, values):
    def render(r):
        return r.figure("f", draw, {"values": values}, "caption")

    return R.Section("digest", "Digest", {}, render, 1)


def test_the_digest_covers_the_data_and_the_plotting_code(checkout):
    def digest(draw, values):
        return R.render_report(checkout, sections=[_one_figure_section(draw, values)]).figures[0].digest

    assert digest(_draw_a, [1.0, 2.0]) == digest(_draw_a, [1.0, 2.0])
    assert digest(_draw_a, [1.0, 2.0]) != digest(_draw_a, [1.0, 2.5])  # the data
    assert digest(_draw_a, [1.0, 2.0]) != digest(_draw_b, [1.0, 2.0])  # the code


def test_bad_inputs_are_named(checkout):
    (checkout / "docs/results/modes.json").write_text("{not json")
    r = _cli("report", "--check", "--root", str(checkout))
    assert r.returncode == 2 and "docs/results/modes.json: not valid JSON" in r.stderr, r.stderr
    (checkout / "docs/results/modes.json").write_text(json.dumps({"aircraft": "Bo-105"}))
    r = _cli("report", "--root", str(checkout))
    assert r.returncode == 2
    assert "docs/results/modes.json: no 'modes' under the top level" in r.stderr
    assert "helisim modes --json --out docs/results/modes.json" in r.stderr
    (checkout / "docs/results/modes.json").unlink()
    r = _cli("report", "--root", str(checkout))
    assert r.returncode == 2 and "docs/results/modes.json: not found" in r.stderr


def test_the_readme_needs_its_headline_block(checkout):
    readme = checkout / "README.md"
    readme.write_text(readme.read_text().replace(R.END_HEADLINE, ""))
    r = _cli("report", "--check", "--root", str(checkout))
    assert r.returncode == 1 and "needs exactly one headline block" in r.stderr
    r = _cli("report", "--root", str(checkout))
    assert r.returncode == 2 and "README.md" in r.stderr and R.BEGIN_HEADLINE in r.stderr


def test_a_section_is_a_small_registered_function(checkout, tmp_path):
    """The registry as another helper would use it: a section from one result file to markdown and a
    figure, a headline row linking to it."""
    res = checkout / "docs/results/example.json"
    res.write_text(json.dumps({"cases": [{"name": "hover", "value": 1.25}, {"name": "80 kn", "value": 2.5}]}))

    def draw(data):
        from matplotlib.figure import Figure

        fig = Figure(figsize=(3, 2))
        fig.subplots().plot(data["values"])
        return fig

    def render(r):
        cases = r.get("ex", "cases")
        r.headline("example value in hover", r.num(cases[0]["value"], ".2f"))
        return (r.table(["case", "value"], [(c["name"], r.num(c["value"], ".2f")) for c in cases]) + "\n\n"
                + r.figure("values", draw, {"values": [c["value"] for c in cases]}, "the values"))

    sec = R.Section("example", "An example", {"ex": ("docs/results/example.json", "helisim example --json")},
                    render, 5)
    ren = R.render_report(checkout, sections=[sec])
    assert "| hover | 1.25 |" in ren.markdown and "![the values](figures/example-values.png)" in ren.markdown
    assert "*From `docs/results/example.json` (written by `helisim example --json`).*" in ren.markdown
    assert "| example value in hover | 1.25 | [An example](docs/validation.md#example) |" in ren.headline
    written = R.write_report(checkout, sections=[sec])
    assert "docs/figures/example-values.png" in written
    assert R.check_report(checkout, sections=[sec]) == []

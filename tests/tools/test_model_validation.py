"""The report sections of the full model against the Bo-105 (``tools/report_sections/model_validation.py``):
rendered from the committed results, a changed result changes the rendering (tables, figures, the
headline), bad results are named, and the off-axis angle of the references."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from tools import report as R
from tools.report_sections import model_validation as MV

ROOT = Path(__file__).resolve().parents[2]
NAMES = ("bo105-rate-damping", "bo105-rate-ablation", "bo105-power-budget", "bo105-hover-trim")


def _sections():
    secs = {s.name: s for s in R.load_sections()}
    return [secs[n] for n in NAMES]


@pytest.fixture
def checkout(tmp_path):
    """A copy of the sections' inputs."""
    for s in _sections():
        for rel, _ in s.inputs.values():
            (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, tmp_path / rel)
    return tmp_path


def _edit(root: Path, rel: str, change) -> None:
    p = root / rel
    doc = json.loads(p.read_text())
    change(doc)
    p.write_text(json.dumps(doc))


def _section_text(md: str, name: str) -> str:
    start = md.index(f'<a id="{name}"></a>')
    nxt = md.find('<a id="', start + 1)
    return md[start:] if nxt < 0 else md[start:nxt]


def test_the_sections_are_registered_with_the_commands_that_write_their_inputs():
    for s in _sections():
        assert s.inputs, s.name
        for rel, command in s.inputs.values():
            assert rel.startswith("docs/results/") and rel in command, (s.name, rel, command)


def test_rendered_from_the_committed_results():
    ren = R.render_report(ROOT, sections=_sections())
    md = ren.markdown
    hover = json.loads((ROOT / "docs/results/linearize_hover.json").read_text())
    d = MV.derivatives(hover)
    ixx, iyy = MV._inertias()
    ap, aq = MV.off_axis(d, ixx, iyy)
    row = (f"| full model, hover | {d['Lp']:.2f} | {d['Mq']:.2f} | {d['Lq']:.2f} | {d['Mp']:.3f} | "
           f"{-d['Lp'] * ixx / 1e3:.1f} | {-d['Mq'] * iyy / 1e3:.1f} | {ap:.0f} | {aq:.0f} |")
    assert row in _section_text(md, "bo105-rate-damping")
    ab = json.loads((ROOT / "docs/results/rate_ablation.json").read_text())
    text = _section_text(md, "bo105-rate-ablation")
    for x in ab["rows"]:
        assert f"| `{x['name']}` | {x['speed_kn']:.0f} | {x['magnitude_p_kNm']:.1f} |" in text
    assert text.count("`rigid_helisim") >= 3 and len(ab["analytic"]) >= 1
    pw = json.loads((ROOT / "docs/results/power_breakdown.json").read_text())
    text = _section_text(md, "bo105-power-budget")
    assert sum(1 for e in pw["points"] if e.get("textbook_kw")) == text.count("\n| ") - 1  # header excluded
    assert "| engine power [kW] |" in _section_text(md, "bo105-hover-trim")
    assert [Path(f.path).name for f in ren.figures] == ["bo105-rate-ablation-roll-rate.png",
                                                        "bo105-power-budget-parts.png"]
    assert "#bo105-rate-damping" in ren.headline and f"{d['Lp']:.2f}, {d['Mq']:.2f} 1/s" in ren.headline


def test_a_changed_result_changes_the_rendering(checkout):
    before = R.render_report(checkout, sections=_sections())

    def faster_roll_damping(doc):
        i = doc["states"].index("p")
        doc["A"][i][i] = -20.0

    _edit(checkout, "docs/results/linearize_hover.json", faster_roll_damping)

    def bigger_default_moment(doc):
        doc["rows"][0]["magnitude_p_kNm"] = 99.5

    _edit(checkout, "docs/results/rate_ablation.json", bigger_default_moment)

    def more_profile_power(doc):
        doc["points"][0]["trim"]["power_breakdown_kw"]["main_rotor_profile"] = 123.4
        doc["points"][0]["trim"]["roll_deg"] = -2.75

    _edit(checkout, "docs/results/power_breakdown.json", more_profile_power)
    after = R.render_report(checkout, sections=_sections())
    assert "| full model, hover | -20.00 |" in after.markdown
    assert "-20.00, " in after.headline and before.headline != after.headline
    assert "| `default` | 0 | 99.5 |" in after.markdown
    assert " 123.4 / " in after.markdown and " 123.4 / " not in before.markdown
    assert "| roll [deg] | -2.75 | -2.8 ± 0.2 | yes |" in after.markdown
    digests = lambda ren: {Path(f.path).name: f.digest for f in ren.figures}  # noqa: E731
    b, a = digests(before), digests(after)
    assert b["bo105-rate-ablation-roll-rate.png"] != a["bo105-rate-ablation-roll-rate.png"]
    assert b["bo105-power-budget-parts.png"] != a["bo105-power-budget-parts.png"]


def test_bad_results_are_named(checkout):
    _edit(checkout, "docs/results/linearize_80kn.json", lambda doc: doc.update(rotor="rom"))
    with pytest.raises(ValueError, match=r"docs/results/linearize_80kn.json: rotor 'rom'.*--rotor full"):
        R.render_report(checkout, sections=_sections())
    shutil.copy2(ROOT / "docs/results/linearize_80kn.json", checkout / "docs/results/linearize_80kn.json")

    def orphan_twin(doc):
        doc["analytic"][0]["twin_of"] = "no_such_variant"

    _edit(checkout, "docs/results/rate_ablation.json", orphan_twin)
    with pytest.raises(ValueError, match=r"rate_ablation.json: the analytic row .* 'no_such_variant'"):
        R.render_report(checkout, sections=_sections())
    _edit(checkout, "docs/results/power_breakdown.json", lambda doc: doc.pop("points"))
    with pytest.raises(R.ReportInputError, match=r"power_breakdown.json: no 'points'.*tools.power_budget"):
        R.render_report(checkout, sections=[s for s in _sections() if s.name == "bo105-power-budget"])


def test_off_axis_angles_of_helisim_are_a_few_degrees():
    H = MV.HELISIM_HOVER
    ap, aq = MV.off_axis(H, H["ixx"], H["iyy"])
    assert 0.0 < ap < 3.0 and 0.0 < aq < 3.0
    # a moment per rate turned by 45 deg in both axes, in the sense of the gyroscopic moment
    d = {"Lp": -1.0 / 1433, "Mp": -1.0 / 4973, "Lq": 1.0 / 1433, "Mq": -1.0 / 4973}
    assert MV.off_axis(d, 1433.0, 4973.0) == pytest.approx((45.0, 45.0))
    # pure damping: on axis
    assert MV.off_axis({"Lp": -2.0, "Mp": 0.0, "Lq": 0.0, "Mq": -1.0}, 1.0, 1.0) == pytest.approx((0.0, 0.0))


def test_the_same_convention_as_the_ablation():
    """The angle from the derivatives equals the ablation's angle from the hub moments per rate (the
    moments per rate are the derivatives times the inertias)."""
    ab = json.loads((ROOT / "docs/results/rate_ablation.json").read_text())
    for x in ab["rows"]:
        d = {"Lp": x["dL_dp"], "Mp": x["dM_dp"], "Lq": x["dL_dq"], "Mq": x["dM_dq"]}
        ap, aq = MV.off_axis(d, 1.0, 1.0)
        assert ap == pytest.approx(x["angle_p_deg"], abs=1e-6)
        assert aq == pytest.approx(x["angle_q_deg"], abs=1e-6)
        assert math.hypot(x["dL_dp"], x["dM_dp"]) / 1e3 == pytest.approx(x["magnitude_p_kNm"], rel=1e-9)

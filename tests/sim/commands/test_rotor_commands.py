"""CLI verbs ``rotor-trim`` and ``rotor-run``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from sim.cli import main

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "scenarios" / "rotor" / "hover_collective_step.toml"


def test_rotor_trim_json_hover(capsys):
    assert main(["rotor-trim", "--speed-kn", "0", "--shaft-angle-deg", "0", "--ct", "0.0049", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ct"] == pytest.approx(0.0049, rel=2e-3)
    assert 12.0 < out["controls_deg"]["theta0"] < 16.0
    assert abs(out["controls_deg"]["theta1s"]) < 0.01
    assert out["power_W"] == pytest.approx(out["hub_mean"]["N"] * out["condition"]["omega_rad_s"])
    assert out["inflow"]["lambda0"] > 0.04
    assert set(out["hub_nbrev_amplitude"]) == {"X", "Y", "Z", "L", "M", "N"}


def test_rotor_trim_text_forward_flight(capsys):
    assert main(["rotor-trim", "--speed-kn", "60", "--shaft-angle-deg", "-4", "--ct", "0.0049"]) == 0
    text = capsys.readouterr().out
    assert "theta0 =" in text and "theta1s =" in text and "power =" in text and "lambda0 =" in text


def test_rotor_trim_bad_input(capsys):
    assert main(["rotor-trim", "--speed-kn", "nan", "--ct", "0.0049"]) == 2
    assert "--speed-kn must be finite" in capsys.readouterr().err


def test_rotor_run_example_writes_history(tmp_path, capsys):
    assert main(["rotor-run", str(EXAMPLE), "--out", str(tmp_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    npz = np.load(out["npz"])
    t = npz["t_s"]
    assert t[-1] == pytest.approx(1.0, abs=2 * (t[1] - t[0]))
    hub = npz["hub_N_Nm"]
    thrust = -hub[:, 2]
    before = thrust[t < 0.2].mean()
    assert thrust[-1] > before * 1.05  # +1 deg collective step at 0.2 s
    meta = json.loads(str(npz["meta"]))
    assert "units" in meta and meta["dpsi_deg"] == 5.0
    header = Path(out["csv"]).read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "psi_rad", "hub_X_N"] and "power_W" in header
    data = np.loadtxt(out["csv"], delimiter=",", skiprows=1)
    assert data.shape == (t.size, len(header))
    assert not list(tmp_path.glob("*.tmp"))


@pytest.mark.parametrize(
    "edit, message",
    [
        (("speed_kn = 0.0", 'speed_kn = "fast"'), "condition.speed_kn = 'fast' must be a finite number"),
        (('kind = "step"', 'kind = "ramp"'), "inputs.theta0_deg.kind = 'ramp' must be one of"),
        (("at_s = 0.2", "at_s = 0.2\nwidth = 3"), "inputs.theta0_deg.width: unknown key"),
        (("duration_s = 1.0", "duration_s = -1.0"), "run.duration_s = -1.0 must be positive"),
        (("amplitude = 1.0", "amplitude = 5.0"), "theta0 (collective) = 1"),  # trim + 5 deg: above 16 deg
    ],
)
def test_rotor_run_bad_scenario_names_file_and_key(tmp_path, capsys, edit, message):
    src = EXAMPLE.read_text()
    assert edit[0] in src
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace(edit[0], edit[1], 1))
    assert main(["rotor-run", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and message in err, err

"""The flight loop with the full aeroelastic rotor: trim is an equilibrium, runs are deterministic,
every shipped scenario flies the manoeuvre it claims, and failures keep what was flown."""

import dataclasses
import json
import math

import numpy as np
import pytest

from sim.conventions import KT
from sim.io.record import read_npz, read_summary
from sim.loop import Flight, FlightDiverged, fly
from sim.scenario import load_scenario, scenarios_dir, shipped_scenarios


@pytest.fixture(scope="module")
def hover_flight():
    sc = load_scenario(scenarios_dir() / "hover.toml")
    return fly(sc, rotor="full", duration=10.0)


def test_hover_holds_trim_with_pilot_model(hover_flight):
    """Started in trim with zero input and the pilot model on, speed drift < 0.1 kn and
    attitude drift < 0.1 deg over 10 s."""
    r = hover_flight
    assert r.summary["status"] == "completed"
    spd = r.channel("airspeed")
    assert np.max(spd) / KT < 0.1
    for ch in ("phi", "theta"):
        v = r.channel(ch)
        assert np.max(np.abs(v - v[0])) < math.radians(0.1), ch
    alt = r.channel("alt")
    assert np.max(np.abs(alt - alt[0])) < 0.5


def test_hover_without_pilot_model_departs_slowly():
    """Pilot model off, zero input: the trim holds initially (it is an equilibrium) and only the known
    unstable hover modes (the hingeless-rotor phugoid-like oscillation) make the state drift."""
    sc = load_scenario(scenarios_dir() / "hover.toml")
    sc = dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, enabled=False))
    r = fly(sc, rotor="full", duration=4.0)
    spd = r.channel("airspeed") / KT
    t = r.channel("t")
    early = spd[t <= 1.0]
    assert np.max(early) < 0.05  # equilibrium: nothing moves in the first second
    assert spd[-1] > early[-1]  # ...and the unstable modes then grow


def test_run_is_deterministic(tmp_path):
    sc = load_scenario(scenarios_dir() / "lateral_cyclic_40kn.toml")
    a = fly(sc, rotor="full", duration=3.0, out_dir=tmp_path / "a")
    b = fly(sc, rotor="full", duration=3.0, out_dir=tmp_path / "b")
    cols = [i for i, n in enumerate(a.schema.names) if n != "frame_wall"]
    assert np.array_equal(a.data[:, cols], b.data[:, cols])
    ra, rb = read_npz(tmp_path / "a" / "history.npz"), read_npz(tmp_path / "b" / "history.npz")
    assert ra.names == rb.names
    s = read_summary(tmp_path / "a" / "summary.json")
    assert s["frames"] == 600 and s["status"] == "completed"
    assert s["trim"]["converged"] is True


def test_outputs_have_units_and_summary(tmp_path, hover_flight):
    sc = load_scenario(scenarios_dir() / "hover.toml")
    r = fly(sc, rotor="full", duration=0.5, out_dir=tmp_path)
    rec = read_npz(tmp_path / "history.npz")
    assert "hub_Z" in rec.names and rec.units[rec.names.index("hub_Z")] == "N"
    assert any(n.startswith("blade1_flap") for n in rec.names)
    header = (tmp_path / "history.csv").read_text().splitlines()[0]
    assert "alt [m]" in header and "theta0 [rad]" in header
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in ("duration_s", "frames", "wall_time_s", "real_time_factor", "end_state", "events"):
        assert key in summary
    assert r.summary["frames"] == 100


def test_divergence_stops_with_message_and_keeps_the_flight(tmp_path):
    """A rotor failure mid-flight (here: the scheduled collective drives the blade pitch out of its
    range) stops the run with a message naming the time and the quantity; what was flown is written."""
    from sim.pilot import ScheduledInput, Step

    sc = load_scenario(scenarios_dir() / "hover.toml")
    step = ScheduledInput("theta0", Step(start=0.5, amplitude=math.radians(10.0)))
    sc = dataclasses.replace(sc, pilot=dataclasses.replace(sc.pilot, enabled=False), inputs=(step,))
    with pytest.raises(FlightDiverged, match=r"t = 0\.50\d s: main rotor: control theta0") as e:
        fly(sc, rotor="full", duration=2.0, out_dir=tmp_path)
    res = e.value.result
    assert res.n_rows == 101  # rows at t = 0, 0.005, ..., 0.5: the frames flown before the failing one
    summary = read_summary(tmp_path / "summary.json")
    assert summary["status"] == "failed" and "theta0" in summary["error"]
    assert read_npz(tmp_path / "history.npz").data.shape[0] == res.n_rows


def _check(sc, r, shortened=False):
    rec = r.data
    names = r.schema.names
    t = rec[:, names.index("t")]
    failures = []
    for ex in sc.expect:
        if ex.window[1] > t[-1] + 1e-9:
            if not shortened:
                failures.append(f"{ex.description}: the flight ended at t = {t[-1]:.2f} s, before its window")
            continue  # shortened run: only the expectations inside the flown window
        val, ok = ex.check(t, rec[:, names.index(ex.channel)])
        print(f"  {sc.name}: {ex.description}: {val} in [{ex.lo}, {ex.hi}] -> {ok}")
        if not ok:
            failures.append(f"{ex.description}: got {val}")
    return failures


@pytest.mark.slow
@pytest.mark.parametrize("path", shipped_scenarios(), ids=lambda p: p.stem)
def test_every_shipped_scenario_flies_its_manoeuvre(path):
    sc = load_scenario(path)
    flight = Flight(sc, rotor="full")
    r = flight.run()
    assert r.summary["status"] in ("completed", "stopped"), r.summary
    failures = _check(sc, r)
    assert not failures, failures


def test_turbulence_is_seeded_and_deterministic():
    """[environment] turbulence = "dryden": the same seed flies the same gusts, another seed others."""
    from sim.scenario import Turbulence

    sc = load_scenario(scenarios_dir() / "hover.toml")
    runs = {}
    for seed in (1, 1, 2):
        s = dataclasses.replace(sc, turbulence=Turbulence(wind_20ft=15 * KT, seed=seed))
        runs.setdefault(seed, []).append(fly(s, rotor="full", duration=1.0).channel("q"))
    assert np.array_equal(runs[1][0], runs[1][1])
    assert not np.array_equal(runs[1][0], runs[2][0])
    assert np.std(runs[1][0]) > 1e-5  # the gusts move the helicopter


def test_rotor_rate_filter_is_the_critically_damped_second_order_low_pass():
    """Step response 1 - (1 + w t) e^{-w t} (exact for a held input), steady input passed unchanged,
    and the gain at the progressing lag frequency (77 rad/s) about 1 / (1 + (77/80)^2)."""
    from sim.loop import ROTOR_RATE_FILTER_RAD_S as W
    from sim.loop import RotorRateFilter

    dt = 0.005
    f = RotorRateFilter(dt)
    r = np.zeros(3)
    f.apply(r)
    out = []
    for _ in range(40):
        r = np.array([1.0, -2.0, 0.5])
        f.apply(r)
        out.append(r.copy())
    t = (np.arange(40) + 1) * dt
    np.testing.assert_allclose(np.array(out)[:, 0], 1 - (1 + W * t) * np.exp(-W * t), atol=1e-12)
    np.testing.assert_allclose(np.array(out)[:, 1], -2 * (1 - (1 + W * t) * np.exp(-W * t)), atol=1e-12)
    g = RotorRateFilter(dt)
    w = 77.0
    ys = []
    for k in range(4000):
        x = np.array([math.sin(w * k * dt), 0.0, 0.0])
        g.apply(x)
        ys.append(x[0])
    amp = np.abs(np.array(ys[2000:])).max()
    assert abs(amp - 1.0 / (1.0 + (w / W) ** 2)) < 0.05

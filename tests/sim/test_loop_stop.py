"""The flight loop stops on the scenario's one stop check, evaluated over the record row.

Regression: ``[stop] time_s`` was validated but ignored by the loop, whose own copy of the check did not
know the stop time: ``scenarios/hover.toml`` with ``time_s`` under ``[stop]`` flew all 30 s, status
``completed``.
"""

import tomllib

import numpy as np
import pytest

from sim.scenario import parse_scenario, scenarios_dir


def _hover_with_stop(**stop):
    doc = tomllib.loads((scenarios_dir() / "hover.toml").read_text())
    doc["stop"] = stop
    return parse_scenario(doc, scenarios_dir() / "hover.toml")


def test_the_loop_stops_at_the_stop_time(tmp_path):
    from sim.io.record import read_summary
    from sim.loop import fly

    sc = _hover_with_stop(time_s=0.5)
    assert sc.duration == 30.0
    r = fly(sc, rotor="rom", out_dir=tmp_path)
    assert r.summary["status"] == "stopped"
    assert r.n_rows == 101 and r.channel("t")[-1] == pytest.approx(0.5)  # rows at 0, 0.005, ..., 0.5
    assert r.events[-1]["event"] == "stopped: time 0.500 s reached the stop time 0.5 s"
    assert read_summary(tmp_path / "summary.json")["duration_s"] == pytest.approx(0.5)


def test_the_loop_stops_on_a_limit_of_the_record_row():
    """A collective step from hover trim (pilot model off) climbs through a stop 0.2 m above the start:
    the run ends at the first row above it, with the message of the same check."""
    from sim.loop import fly

    doc = tomllib.loads((scenarios_dir() / "hover.toml").read_text())
    doc.update(pilot={"enabled": False}, expect=[], stop={"altitude_above_m": 100.2, "time_s": 10.0},
               inputs=[{"channel": "collective", "kind": "step", "start_s": 0.05, "amplitude": 0.1}])
    sc = parse_scenario(doc, scenarios_dir() / "hover.toml")
    r = fly(sc, rotor="rom")
    alt = r.channel("alt")
    assert r.summary["status"] == "stopped" and r.channel("t")[-1] < 10.0
    assert alt[-1] > 100.2 and np.all(alt[:-1] <= 100.2)
    assert r.events[-1]["event"] == "stopped: " + sc.stop.check_row(r.data[-1], r.schema)
    assert r.events[-1]["event"].startswith("stopped: altitude 100.2 m above 100.2 m")

"""tools/free_response.py: the trimmed isolated rotor's free response and its growth rate."""

from __future__ import annotations

import pytest

from tools import free_response


def test_too_few_revolutions_are_refused():
    with pytest.raises(ValueError, match="revs 10: at least 20"):
        free_response.free_response(None, 0.1, 0.01, revs=10)


def test_the_command_names_a_bad_argument(capsys):
    assert free_response.main(["--mu", "0.1", "--mu-z", "0.0", "--revs", "5"]) == 2
    assert "revs 5" in capsys.readouterr().err


@pytest.mark.slow
def test_a_pulse_dies_out_in_forward_flight():
    """At 0.2 advance ratio the rotor's aerodynamic flap damping and the lag modes' structural damping
    make every motion decay: a negative growth rate, and a departure that falls from the pulse on."""
    r = free_response.free_response(None, 0.2, 0.015, revs=40)
    assert r["sigma_1_s"] < 0.0
    assert r["peaks"][-1][0] < 0.5 * r["peaks"][0][0] and r["peaks"][-1][1] < 0.5 * r["peaks"][0][1]
    assert r["wake_curvature"] and 0.0 < r["omega_rad_s"]

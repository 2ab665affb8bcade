"""The pilot model's compiled law (sim/core/pilot_law.py) against the Python law it compiles
(sim.pilot.Autopilot, the slow twin): the same commands and states, bit for bit, on the states of every
shipped scenario's flight and on phases made to reach every branch (profiles, flight path, heading and
yaw-rate targets, open-loop inceptors, saturation and anti-windup); its NumPy-semantics helpers against
NumPy."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.conventions import KT
from sim.core import state as S
from sim.core.pilot_law import RATE_FILTER_S, interp_scalar, pilot_reset, pilot_state, pilot_step, wrap_angle
from sim.pilot import RATE_FILTER_S as PY_RATE_FILTER_S
from sim.pilot import Autopilot, Phase, Target, _wrap, default_gains, pilot_tables
from sim.scenario import load_scenario, shipped_scenarios

DT = 0.005
PILOT_ORDER = [S.I_U, S.I_V, S.I_W, S.I_P, S.I_Q, S.I_R, S.I_Q0, S.I_Q1, S.I_Q2, S.I_Q3, S.I_XN, S.I_YE,
               S.I_ZD]


def test_the_rate_gyro_time_constant_is_the_python_one():
    assert RATE_FILTER_S == PY_RATE_FILTER_S


@settings(deadline=None)  # the first call compiles
@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_wrap_is_the_python_wrap(a):
    assert wrap_angle(a) == _wrap(a)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-100, 100, allow_nan=False), min_size=1, max_size=6, unique=True),
       st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=6, max_size=6),
       st.floats(-150.0, 150.0, allow_nan=False))
def test_interp_scalar_is_numpy_interp(xp, fp, x):
    xp = np.array(sorted(xp))
    fp = np.array(fp[: len(xp)])
    pad = np.r_[np.zeros(2), xp], np.r_[np.zeros(2), fp]
    assert interp_scalar(x, pad[0], pad[1], 2, len(xp)) == np.interp(x, xp, fp)
    for knot in xp:  # at the knots exactly
        assert interp_scalar(knot, pad[0], pad[1], 2, len(xp)) == np.interp(knot, xp, fp)


def _states(rows, names, lam=0.0):
    """Airframe states (n, N_STATE) from a record's rows."""
    ix = {n: i for i, n in enumerate(names)}
    x = np.zeros((len(rows), S.N_STATE))
    for name, i in (("x_n", S.I_XN), ("y_e", S.I_YE), ("z_d", S.I_ZD), ("u", S.I_U), ("v", S.I_V),
                    ("w", S.I_W), ("q0", S.I_Q0), ("q1", S.I_Q1), ("q2", S.I_Q2), ("q3", S.I_Q3),
                    ("p", S.I_P), ("q", S.I_Q), ("r", S.I_R)):
        x[:, i] = rows[:, ix[name]]
    x[:, S.I_LAM_TR] = lam
    return x


def _both(autopilot, states, scheduled, times, dt=DT):
    """Drive the Python law and the compiled one with the same states; assert the same commands and
    states every frame. Returns the Python commands (n, 4)."""
    tb = pilot_tables(autopilot)
    ps = pilot_state()
    autopilot.reset(states[0][PILOT_ORDER], times[0])
    pilot_reset(tb, ps, states[0], times[0])
    assert np.array_equal(ps.rates, autopilot.rates) and np.array_equal(ps.ref, autopilot.reference)
    out = []
    for k, x in enumerate(states):
        cmd = autopilot.step(times[k], x[PILOT_ORDER], dt, scheduled=scheduled[k])
        pilot_step(tb, ps, x, times[k], dt, scheduled[k])
        assert np.array_equal(ps.cmd, cmd), (k, ps.cmd, cmd)
        for a, b in ((ps.integ, autopilot.integrators), (ps.bias, autopilot.bias),
                     (ps.u_fb, autopilot.u_fb), (ps.sat, autopilot.saturated), (ps.rates, autopilot.rates),
                     (ps.ref, autopilot.reference), (ps.err, autopilot.error)):
            assert np.array_equal(a, b), k
        assert autopilot.phases[int(ps.iphase[0])] is autopilot.phase
        out.append(cmd)
    return np.array(out)


@pytest.fixture(scope="module")
def flights():
    """Every shipped scenario flown with the ROM rotor (the compiled loop), as the states the law sees."""
    from sim.loop import Flight

    out = {}
    for path in shipped_scenarios():
        sc = load_scenario(path)
        fl = Flight(sc, rotor="rom")
        res = fl.run()
        out[sc.name] = (fl, res)
    return out


@pytest.mark.parametrize("name", [p.stem for p in shipped_scenarios()])
def test_compiled_law_is_the_python_law_on_every_shipped_scenario(flights, name):
    fl, res = flights[name]
    if fl.autopilot is None:
        pytest.skip("no pilot model in this scenario")
    states = _states(res.data[:-1], res.schema.names)
    ap = Autopilot(fl.autopilot.gains, fl.autopilot.phases, fl.trim_inceptors, fl.autopilot.altitude0,
                   fl.autopilot.wind)
    cmds = _both(ap, states, fl.plan.inceptors, fl.times)
    # and they are the commands the flight flew (the record's inceptors are the clipped commands)
    rec = res.data[1:, [res.schema.index(c) for c in ("stick_lat", "stick_lon", "collective", "pedal")]]
    assert np.array_equal(np.clip(cmds, [-1, -1, 0, -1], 1), rec)


def _branchy_phases():
    kn = KT
    return (
        Phase(0.0, "hold", (Target("speed"), Target("altitude"), Target("heading"))),
        Phase(0.5, "profile", (Target("speed", 30 * kn, ramp=1.0),
                               Target("flight_path", times=(0.0, 0.5, 1.0), values=(0.0, -0.05, -0.08)),
                               Target("heading", math.radians(170.0), ramp=0.7)), open_loop=("pedal",)),
        Phase(1.2, "turn", (Target("yaw_rate", math.radians(10.0), ramp=0.3), Target("climb_rate", 1.0)),
              sas=True, attitude=True),
        Phase(1.6, "attitude", (Target("roll", math.radians(8.0)),
                                Target("pitch", math.radians(-4.0), ramp=0.2), Target("lateral_speed", 1.0)),
              open_loop=("collective",)),
        Phase(2.0, "path", (Target("flight_path", math.radians(-3.0), ramp=0.4),)),
    )


@pytest.mark.parametrize("anti_windup", [True, False])
def test_compiled_law_reaches_every_branch_like_the_python_law(anti_windup):
    """Synthetic states (a wandering, turning, climbing trajectory) through phases with every kind of target,
    gains large enough to saturate the inceptors and their rates (anti-windup on and off), a wind."""
    n = 500
    t = np.arange(n) * DT
    rng = np.random.default_rng(4)
    states = np.zeros((n, S.N_STATE))
    psi = 0.3 + 1.5 * t
    phi, theta = 0.1 * np.sin(3 * t), -0.05 + 0.04 * np.cos(2 * t)
    for k in range(n):
        from sim.conventions import euler_to_quat

        states[k, S.I_Q0:S.I_Q3 + 1] = euler_to_quat(phi[k], theta[k], psi[k])
    states[:, S.I_U] = 15 + 10 * np.sin(0.7 * t) + 0.1 * rng.standard_normal(n)
    states[:, S.I_V] = 2 * np.cos(1.3 * t)
    states[:, S.I_W] = 1.5 * np.sin(2.1 * t)
    states[:, S.I_P:S.I_R + 1] = 0.2 * rng.standard_normal((n, 3))
    states[:, S.I_ZD] = -5 * t + np.sin(t)
    gains = default_gains()
    big = type(gains)(gains.speeds, 8.0 * gains.K, 30.0 * gains.Ki, gains.i_limit, np.full(4, 0.8))
    ap = Autopilot(big, _branchy_phases(), [0.05, -0.1, 0.55, 0.02], altitude0=300.0,
                   wind_ned=(3.0, -2.0, 0.5), anti_windup=anti_windup)
    sched = 0.05 * np.sin(np.outer(t, [1.0, 2.0, 3.0, 4.0]))
    cmds = _both(ap, states, sched, t)
    assert np.any(cmds == 1.0) or np.any(cmds == -1.0)  # saturated
    assert len({tuple(np.round(c, 6)) for c in cmds}) > 100

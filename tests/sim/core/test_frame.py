"""rom_airframe_frame (the loop's one compiled physics frame with the ROM rotor) is the kernels it replaces,
called one by one; its error statuses; the kernel source in pure Python (NUMBA_DISABLE_JIT=1) gives the
compiled numbers; no allocation per frame.

The ROM step itself is checked against the slow NumPy twin in tests/sim/rotor/test_rom.py (RomRotor.step
is a wrapper of :func:`sim.core.rom_step.rom_step`)."""

import os
import subprocess
import sys

import numpy as np
import pytest

from rotor_db.query import STATUS_BAD_DT
from sim.airframe import airframe_params
from sim.config.aircraft import load_aircraft
from sim.core import state as S
from sim.core.airframe import N_DIAG, N_HUB_MOTION, airframe_frame, airframe_work, hub_motion_kernel
from sim.core.frame import rom_airframe_frame
from sim.core.rom_step import STATUS_BAD_OMEGA, rom_step
from sim.rotor.rom import RomRotor
from tests.sim.core.rom_synthetic import make_flyable_db

CFG = load_aircraft()
AP = airframe_params(CFG)
OMEGA = CFG.main_rotor.omega
DT = 0.005
WIND = np.array([2.0, -1.0, 0.3])


def _start():
    x = S.new_state(vel_body=(25.0, 1.0, 1.5), rates=(0.05, -0.02, 0.1), lam_tr=0.05)
    xdot = np.zeros(S.N_STATE)
    # angular accelerations that must not reach the rotor
    xdot[S.I_U], xdot[S.I_W], xdot[S.I_P], xdot[S.I_Q] = 0.3, -0.2, 0.4, -0.3
    return x, xdot


def _pitch(k):
    return np.array([0.23 + 0.01 * np.sin(0.3 * k), -0.02 + 0.005 * np.cos(0.2 * k), 0.01, 0.12])


def _one_by_one(rotor, n):
    """The frame as separate calls: hub motion of the predicted mid-frame state without angular
    acceleration, ROM step, airframe frame with the step-mean loads."""
    m, w, s, radius, tau, a2, loads = rotor.frame_arrays()
    x, xdot = _start()
    wk, diag, hm, hm_rec = airframe_work(), np.zeros(N_DIAG), np.zeros(N_HUB_MOTION), np.zeros(N_HUB_MOTION)
    gh, gb = np.array([0.1, 0.0, -0.2]), np.array([0.2, 0.1, 0.0])
    out = []
    for k in range(n):
        xh = xdot.copy()
        xh[S.I_P:S.I_R + 1] = 0.0
        hub_motion_kernel(x + 0.5 * DT * xdot, xh, WIND, gh, AP, hm)
        p = _pitch(k)
        st_r = rom_step(m, w, s, hm, p[0], p[1], p[2], OMEGA, DT, radius, tau, a2, loads)
        st = airframe_frame(x, s.loads_mean, p[3], WIND, gb, 0.0, AP, DT, wk, diag, xdot, np.zeros(3), hm_rec)
        out.append(((st_r, *st), x.copy(), xdot.copy(), diag.copy(), hm.copy(), hm_rec.copy(), loads.copy(),
                    s.r.copy()))
    return out


def _fused(rotor, n):
    m, w, s, radius, tau, a2, loads = rotor.frame_arrays()
    x, xdot = _start()
    wk, diag, hm, hm_rec = airframe_work(), np.zeros(N_DIAG), np.zeros(N_HUB_MOTION), np.zeros(N_HUB_MOTION)
    gh, gb = np.array([0.1, 0.0, -0.2]), np.array([0.2, 0.1, 0.0])
    xh = np.empty(S.N_STATE)
    out = []
    for k in range(n):
        sts = rom_airframe_frame(x, xdot, xh, WIND, gh, gb, 0.0, AP, _pitch(k), OMEGA, DT, m, w, s, radius,
                                 tau, a2, loads, hm, wk, diag, np.zeros(3), hm_rec)
        out.append((tuple(sts), x.copy(), xdot.copy(), diag.copy(), hm.copy(), hm_rec.copy(), loads.copy(),
                    s.r.copy()))
    return out


@pytest.mark.parametrize("a2,tau", [(False, 0.0), (True, 0.3)])
def test_fused_frame_is_bit_identical_to_the_separate_calls(a2, tau):
    db = make_flyable_db(seed=5, a2=a2)
    a = _one_by_one(RomRotor(db, param_time_constant=tau), 25)
    b = _fused(RomRotor(db, param_time_constant=tau), 25)
    for fa, fb in zip(a, b, strict=True):
        assert fa[0] == fb[0] == (0, 0, 0)
        for u, v in zip(fa[1:], fb[1:], strict=True):
            assert np.array_equal(u, v)
    assert np.ptp([f[7][0] for f in a]) > 0.0 and not np.array_equal(a[0][1], a[-1][1])  # it moved
    # the hub motion given to the rotor has no angular acceleration, the recorded one has
    assert np.all(a[-1][4][9:12] == 0.0) and np.any(a[-1][5][9:12] != 0.0)


def test_errors_stop_before_the_airframe():
    rotor = RomRotor(make_flyable_db())
    m, w, s, radius, tau, a2, loads = rotor.frame_arrays()
    x, xdot = _start()
    x0 = x.copy()
    wk, diag, hm, hm_rec = airframe_work(), np.zeros(N_DIAG), np.zeros(N_HUB_MOTION), np.zeros(N_HUB_MOTION)
    z3 = np.zeros(3)
    args = (m, w, s, radius, tau, a2, loads, hm, wk, diag, z3, hm_rec)
    p = _pitch(0)
    assert rom_airframe_frame(x, xdot, np.empty(S.N_STATE), WIND, z3, z3, 0.0, AP, p, 0.0, DT, *args) == (
        STATUS_BAD_OMEGA, 0, 0)
    assert rom_airframe_frame(x, xdot, np.empty(S.N_STATE), WIND, z3, z3, 0.0, AP, p, OMEGA, 0.0, *args) == (
        STATUS_BAD_DT, 0, 0)
    assert np.array_equal(x, x0) and np.all(loads == 0.0) and s.flags[0] == 0  # nothing stepped
    p[1] = np.nan
    st = rom_airframe_frame(x, xdot, np.empty(S.N_STATE), WIND, z3, z3, 0.0, AP, p, OMEGA, DT, *args)
    assert st[0] < 0 and np.array_equal(x, x0)
    with pytest.raises(ValueError, match="not finite.*controls"):
        rotor.frame_status(st[0], hm, (p[0], p[1], p[2], OMEGA), DT)
    with pytest.raises(ValueError, match="rotor speed"):
        rotor.frame_status(STATUS_BAD_OMEGA, hm, (p[0], p[1], p[2], 0.0), DT)


def test_kernel_source_in_pure_python_gives_the_compiled_numbers():
    """NUMBA_DISABLE_JIT=1 (coverage sees the kernel source): the same frames as the compiled kernel, to
    rounding (Python's math.hypot is not the C library's)."""
    code = """
import numpy as np
from sim.rotor.rom import RomRotor
from tests.sim.core.rom_synthetic import make_flyable_db
import tests.sim.core.test_frame as T
out = T._fused(RomRotor(make_flyable_db(seed=5, a2=True), param_time_constant=0.3), 8)
np.save(__import__("sys").argv[1], np.array([np.concatenate([np.r_[f[0]], *f[1:]]) for f in out]))
"""
    path = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"frame_nojit_{os.getpid()}.npy")
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=os.getcwd())
    run = subprocess.run([sys.executable, "-c", code, path], capture_output=True, text=True, env=env,
                         timeout=300)
    assert run.returncode == 0, run.stderr
    slow = np.load(path)
    os.unlink(path)
    out = _fused(RomRotor(make_flyable_db(seed=5, a2=True), param_time_constant=0.3), 8)
    fast = np.array([np.concatenate([np.r_[f[0]], *f[1:]]) for f in out])
    np.testing.assert_allclose(slow, fast, rtol=1e-12, atol=1e-9)


def test_no_allocation_per_frame():
    """NRT allocation counter: 10 and 500 frames flown inside one compiled call allocate the same."""
    code = """
import numpy as np
from numba.core.runtime import rtsys
import numba
from rotor_db.jit import NUMBA_OPTIONS
from sim.airframe import airframe_params
from sim.config.aircraft import load_aircraft
from sim.core import state as S
from sim.core.airframe import N_DIAG, N_HUB_MOTION, airframe_work
from sim.core.frame import rom_airframe_frame
from sim.rotor.rom import RomRotor
from tests.sim.core.rom_synthetic import make_flyable_db

@numba.njit(**dict(NUMBA_OPTIONS, cache=False))  # the project's options; a -c script cannot be cached
def fly(n, x, xdot, xh, wind, g, ap, pitch, om, dt, m, w, s, radius, tau, a2, loads, hm, wk, diag, hm_rec):
    for _ in range(n):
        rom_airframe_frame(x, xdot, xh, wind, g, g, 0.0, ap, pitch, om, dt, m, w, s, radius, tau, a2, loads,
                           hm, wk, diag, g, hm_rec)

cfg = load_aircraft(); ap = airframe_params(cfg)
m, w, s, radius, tau, a2, loads = RomRotor(make_flyable_db(a2=True), param_time_constant=0.2).frame_arrays()
def run(n, count=True):
    x = S.new_state(vel_body=(20.0, 0.0, 1.0)); xdot = np.zeros(S.N_STATE)
    args = (x, xdot, np.zeros(S.N_STATE), np.zeros(3), np.zeros(3), ap, np.array([0.23, 0.0, 0.01, 0.1]),
            cfg.main_rotor.omega, 0.005, m, w, s, radius, tau, a2, loads, np.zeros(N_HUB_MOTION),
            airframe_work(), np.zeros(N_DIAG), np.zeros(N_HUB_MOTION))
    a = rtsys.get_allocation_stats().alloc if count else 0
    fly(n, *args)
    return rtsys.get_allocation_stats().alloc - a
run(2, count=False)
print(run(10), run(500))
"""
    env = dict(os.environ, NUMBA_NRT_STATS="1", PYTHONPATH=os.getcwd())
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    n10, n500 = map(int, out.stdout.split())
    assert n10 == n500


# ---------------------------------------------------------------------------- the loop's frame with actuators
def _twin_actuators(inc, pitch, dt, cp):
    """NumPy twin of the rate-limited actuators (sim/core/actuators.py docstring): clip the inceptors,
    map linearly end stop to end stop, move each pitch at most rate*dt towards its command, keep it in
    range. Returns (clipped inceptors, new pitches)."""
    lim_lo = np.array([-1.0, -1.0, 0.0, -1.0])
    c = np.clip(np.asarray(inc, float), lim_lo, 1.0)
    # pitch order theta0 (collective), theta1s (stick_lon, forward -> low), theta1c (stick_lat), tail (pedal)
    frac = np.array([c[2], 0.5 * (1.0 - c[1]), 0.5 * (1.0 - c[0]), 0.5 * (1.0 - c[3])])
    cmd = cp.lo + frac * (cp.hi - cp.lo)
    step = np.clip(cmd - pitch, -cp.rate * dt, cp.rate * dt)
    return c, np.clip(pitch + step, cp.lo, cp.hi)


def _loop_frames(rotor, n, incs, pitch_incs, generator):
    """rom_loop_frame (or its generator) on a frame buffer: per frame the statuses, copies of the arrays."""
    from sim.controls import control_params
    from sim.core.frame import frame_buffer, rom_loop_frame, rom_loop_frames

    m, w, s, radius, tau, a2, loads = rotor.frame_arrays()
    cp = control_params(CFG)
    fbv = frame_buffer(WIND, cp, OMEGA, DT, radius, tau, a2)
    x, xdot = _start()
    fbv.x[:], fbv.xdot[:] = x, xdot
    fbv.gust_hub[:], fbv.gust_body[:] = (0.1, 0.0, -0.2), (0.2, 0.1, 0.0)
    act = np.array([0.2, -0.01, 0.005, 0.1])
    kb = np.zeros(5, np.int64)
    args = (kb, fbv.fb, incs, pitch_incs, act, AP, m, w, s, loads, airframe_work())
    nxt = rom_loop_frames(*args).__next__
    out = []
    for k in range(n):
        if generator:  # it flies frame kb[0], advances it, statuses in kb[1:5], yields 0 when all as usual
            assert kb[0] == k
            flag = nxt()
            sts = tuple(kb[1:5].tolist())
            assert flag == (0 if sts[0] != 2 and sts[1:] == (0, 0, 0) else 1) and kb[0] == k + 1
        else:
            kb[0] = k
            sts = rom_loop_frame(*args)
        out.append((tuple(sts), fbv.x.copy(), fbv.xdot.copy(), fbv.diag.copy(), fbv.hm.copy(),
                    fbv.hm_rec.copy(), loads.copy(), s.r.copy(), act.copy(), fbv.pitch.copy(),
                    fbv.inc.copy()))
    return out, cp


def _incs(n):
    k = np.arange(n)[:, None]
    inc = np.array([0.05, -0.1, 0.55, 0.02]) + 0.6 * np.sin(0.4 * k + np.array([0.0, 1.0, 2.0, 3.0]))
    inc[3, 1] = 1.7  # out of range: clipped
    return np.ascontiguousarray(inc), 1e-3 * np.cos(0.3 * k + np.array([0.5, 1.5, 2.5, 3.5]))


@pytest.mark.parametrize("generator", [False, True])
def test_loop_frame_is_the_actuators_then_the_frame(generator):
    """rom_loop_frame = the actuator kernel (checked against its NumPy twin here), the pitch increments
    added, then rom_airframe_frame: bit-identical to those separate calls; the generator gives the same."""
    from sim.core.actuators import actuator_step

    n = 20
    incs, pinc = _incs(n)
    db = make_flyable_db(seed=5, a2=True)
    got, cp = _loop_frames(RomRotor(db, param_time_constant=0.3), n, incs, pinc, generator)
    rotor = RomRotor(db, param_time_constant=0.3)
    m, w, s, radius, tau, a2, loads = rotor.frame_arrays()
    x, xdot = _start()
    wk, diag, hm, hm_rec = airframe_work(), np.zeros(N_DIAG), np.zeros(N_HUB_MOTION), np.zeros(N_HUB_MOTION)
    gh, gb = np.array([0.1, 0.0, -0.2]), np.array([0.2, 0.1, 0.0])
    act = np.array([0.2, -0.01, 0.005, 0.1])
    twin_act = act.copy()
    for k in range(n):
        c_twin, twin_act = _twin_actuators(incs[k], twin_act, DT, cp)
        sta = actuator_step(incs[k], act, DT, cp, np.empty(4))
        np.testing.assert_allclose(act, twin_act, rtol=0, atol=1e-15)
        pitch = act + pinc[k]
        sts = rom_airframe_frame(x, xdot, np.empty(S.N_STATE), WIND, gh, gb, 0.0, AP, pitch, OMEGA, DT, m, w,
                                 s, radius, tau, a2, loads, hm, wk, diag, np.zeros(3), hm_rec)
        want = ((sta, *sts), x, xdot, diag, hm, hm_rec, loads, s.r, act, pitch, c_twin)
        g = got[k]
        assert g[0] == want[0] and g[0][1:] == (0, 0, 0)
        for u, v in zip(g[1:], want[1:], strict=True):
            assert np.array_equal(u, v)
    assert got[3][0][0] == 1 and got[3][10][1] == 1.0  # the clipped inceptor is recorded clipped
    assert len({tuple(g[8]) for g in got}) > 10  # the actuators move (rate limited)


def test_loop_frame_holds_on_a_non_finite_inceptor():
    from sim.core.actuators import STATUS_NAN

    incs, pinc = _incs(4)
    incs[0, 2] = np.nan
    got, _ = _loop_frames(RomRotor(make_flyable_db(seed=5)), 1, incs, pinc, True)
    (sts, x, *_rest), = got
    act, pitch = got[0][8], got[0][9]
    assert sts == (STATUS_NAN, 0, 0, 0)
    assert np.array_equal(act, [0.2, -0.01, 0.005, 0.1]) and np.all(pitch == 0.0)  # held, nothing stepped
    assert np.array_equal(x, _start()[0])

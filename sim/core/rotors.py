"""The compiled rotor interface: every frame-stepped rotor of the aircraft stepped inside the flight kernel.

An aircraft has a list of rotors (``sim.rotorset.RotorSpec`` on the Python side): the main rotors and
the tail rotor, each with its hub position ``r_hub`` (body axes from the reference point O [m]), its
shaft axes ``S`` (``v_shaft = S v_body``), its sense of rotation, the actuator channels of its collective
and cyclic pitches (``sim.core.flight``: the mixing from the four inceptors), and its model. Per model
the coupling rule with the airframe (the rotor and the airframe exchange held values once per frame):

``ROTOR_ROM`` (a step-mean rotor: the ROM, :func:`sim.rotor.rom_step.rom_step`), coupling CENTRED
    the rotor gets the hub motion of the state predicted at the middle of the frame, ``x + (dt/2) x'``,
    and the airframe holds the rotor's loads averaged over the step (``RomStepState.loads_mean``): second
    order in the coupling (at 200 Hz the responses to 0.1 deg pitch steps match the continuous linear
    model within 1.4 % on axis, against 2.2-8 % with the frame-start motion and end-of-step loads:
    ``docs/linearize.md``);
``ROTOR_FULL`` (a time-marching rotor: the full aeroelastic model, ``dynamics.advance`` over the frame in
    sub-steps of its azimuth step), coupling RATE LOW-PASS
    the rotor gets the hub motion at the frame start with its body rates through a critically damped
    second-order low-pass (:data:`ROTOR_RATE_FILTER_RAD_S`, exact for inputs held over the frame), the
    airframe holds its loads at the end of the frame. Why the filter: through the body rates the
    explicit coupling drove the full rotor's progressing lag mode (77 rad/s, 1 % damped) unstable in
    closed-loop flight; the filter halves the loop gain there for 2 atan(w / 80) of phase;
the tail rotor (``"disc"``: a Bailey actuator disc with a Pitt-Peters uniform inflow state in the
    airframe state, ``sim.core.tail_rotor``), coupling IN THE DERIVATIVE
    evaluated at every RK4 stage of the airframe (``ap.tr``: its position and sense); not stepped here.

In every case the hub motion has no angular acceleration (the blades' rotational inertia stays in the
rigid body, ``sim/airframe.py``). Loads are on the airframe at the hub in its shaft axes; they go to body
axes about O, ``F_b = S^T F_s``, ``M_b = S^T M_s + r_hub x F_b``, and are summed over the rotors in list
order into one held load (``RotorSet.body``). A model knows one sense of rotation (both shipped models
turn anticlockwise seen from above); a rotor of the other sense is its mirror image in the shaft x-z
plane (``RotorSet.mirror``): the hub motion goes in mirrored (``v_y``, ``p``, ``r``, ``a_y``, ``p'``,
``r'`` change sign: velocities are vectors, rates pseudo-vectors) and the loads come out mirrored
(``Y``, ``L``, ``N``); the cyclic pitches are the rotor's own (azimuth from the tail in its direction
of rotation).

Numba wants one type per list, so the kernel takes the rotors grouped by model: ``roms``, a tuple of
:class:`RomEntry`, and ``fulls``, a tuple of :class:`FullEntry` (``None`` for an empty group), each entry
naming its place ``i`` in the list; everything per rotor that does not depend on the model is in the
arrays of one :class:`RotorSet`, row ``i``. A new model is a new entry type, a group and its step.
Statuses, never exceptions: :func:`step_rotors` returns ``(code, i)`` (``RS_*``; ``RotorSet.status[i]``
the model's own status); the Python side (``sim.rotorset``) turns them into messages.
No allocation, no I/O.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit
from sim.core import state as S
from sim.core.airframe import N_HUB_MOTION, hub_motion_at, shaft_to_body_loads
from sim.rotor.aeroelastic import dynamics as dyn
from sim.rotor.rom_step import INFO_BETA, INFO_CT, INFO_CT_SLOW, INFO_MU, INFO_MU_Z, rom_step

__all__ = [
    "ROTOR_ROM", "ROTOR_FULL", "ROTOR_RATE_FILTER_RAD_S", "RS_OK", "RS_ROM_ERROR", "RS_FULL_CONTROL",
    "RS_FULL_HUB", "RS_FULL_DIVERGED", "N_TRACE", "RotorSet", "RomEntry", "FullEntry", "rotor_set",
    "rate_filter_coefficients", "rate_filter_apply", "mirror_hub_motion", "mirror_loads", "step_rotors",
    "rotor_state_values",
]

ROTOR_ROM = 0
ROTOR_FULL = 1

ROTOR_RATE_FILTER_RAD_S = 80.0
"""[rad/s] Cutoff of the critically damped second-order low-pass on the body rates given to a
time-marching rotor (module docstring)."""

RS_OK = 0
RS_ROM_ERROR = 1
"""A ROM step returned an error status (< 0, in ``RotorSet.status[i]``): nothing was stepped after it."""
RS_FULL_CONTROL = 2
"""A full rotor's blade pitch is not finite or outside its control range (not stepped)."""
RS_FULL_HUB = 3
"""A full rotor's hub motion is not finite, or its density or speed of sound not positive (not stepped)."""
RS_FULL_DIVERGED = 4
"""A full rotor's march left the admissible range (``FullEntry.status``: step, blade, quantity)."""

N_TRACE = N_HUB_MOTION + 4 + 6
"""Columns of a rotor-input trace row: the hub motion given (14), theta0, theta1s, theta1c [rad], Omega
[rad/s], the loads at the end of the step (6) (the model's frame)."""


class RotorSet(NamedTuple):
    """Per-rotor arrays of the kernel (row ``i`` = rotor ``i`` of the list) and the summed loads.

    Geometry and data: ``r_hub`` (n, 3) [m]; ``shaft`` (n, 3, 3) ``S``; ``mirror`` (n,) 1.0 for a rotor
    turning the other way than its model; ``omega`` (n,) rotor speed [rad/s]; ``chan`` (n, 3) int64 the
    actuator channels of theta0, theta1s, theta1c.
    Per frame (written by :func:`step_rotors`): ``hm`` (n, N_HUB_MOTION) the hub motion given (the
    model's frame); ``pitch`` (n, 3) the pitches given [rad]; ``loads`` (n, 6) the loads on the airframe
    at the end of the step, ``held`` (n, 6) those held over the frame (shaft axes of the rotor, its own
    sense: physical); ``status`` (n,) int64 the model's status; ``flag`` (n,) int64 1 while a ROM was out
    of its envelope (its status > 0), ``flag_seen`` (n,) int64 the flags the Python side has acted on
    (``sim.core.flight``: an event when they differ); ``body`` (6,) the held loads of all rotors about O in
    body axes;
    ``power`` (2,) their shaft power held / at the end of the step [W]. Work: ``xw``, ``xdot_hub``
    (N_STATE,), ``tmp`` (6,)."""

    r_hub: np.ndarray
    shaft: np.ndarray
    mirror: np.ndarray
    omega: np.ndarray
    chan: np.ndarray
    hm: np.ndarray
    pitch: np.ndarray
    loads: np.ndarray
    held: np.ndarray
    status: np.ndarray
    flag: np.ndarray
    flag_seen: np.ndarray
    body: np.ndarray
    power: np.ndarray
    xw: np.ndarray
    xdot_hub: np.ndarray
    tmp: np.ndarray


def rotor_set(r_hub, shaft, mirror, omega, chan) -> RotorSet:
    """A :class:`RotorSet` for ``n`` rotors (arrays as its docstring), per-frame arrays zeroed."""
    r_hub = np.ascontiguousarray(r_hub, dtype=float).reshape(-1, 3)
    n = r_hub.shape[0]
    z = np.zeros
    return RotorSet(r_hub, np.ascontiguousarray(shaft, dtype=float).reshape(n, 3, 3),
                    np.ascontiguousarray(mirror, dtype=float).reshape(n),
                    np.ascontiguousarray(omega, dtype=float).reshape(n),
                    np.ascontiguousarray(chan, dtype=np.int64).reshape(n, 3),
                    z((n, N_HUB_MOTION)), z((n, 3)), z((n, 6)), z((n, 6)), z(n, np.int64), z(n, np.int64),
                    z(n, np.int64),
                    z(6), z(2), z(S.N_STATE), z(S.N_STATE), z(6))


class RomEntry(NamedTuple):
    """A ROM rotor of the list (``sim.rotor.rom.RomRotor.frame_arrays``): its place ``i``, the query model
    and work ``m``, ``w``, its :class:`~sim.rotor.rom_step.RomStepState` ``s``, ``radius`` [m], scheduling
    time constant ``tau`` [s], ``has_a2``, and ``loads`` (6,) the rotor's own loads array (its model
    frame)."""

    i: int
    m: tuple
    w: tuple
    s: tuple
    radius: float
    tau: float
    has_a2: bool
    loads: np.ndarray


class FullEntry(NamedTuple):
    """A full aeroelastic rotor of the list (``sim.rotorset.full_entry``): its place ``i``; the
    model's ``P`` (``dynamics.KernelParams``) and airfoil table ``tab``; its state ``y``, ``clock`` (t,
    psi), ``hist``, ``hist_info`` (the rotor object's own arrays, updated in place); the input row ``row``
    (1, N_INPUT) and the output buffers of ``dynamics.advance`` for ``n_sub`` sub-steps of ``dt_sub`` [s]
    (``out_*``, ``status`` (4,) int64, ``k_done`` (1,) int64 the sub-steps completed); the control range
    ``lo``, ``hi`` (3,) [rad]; the rate low-pass: coefficients ``filt`` (6,)
    (:func:`rate_filter_coefficients`), state ``filt_y`` (3, 2), ``filt_on`` (1,) int64 (0: starts at the
    next input); ``loads`` (6,) the rotor's loads array (its model frame)."""

    i: int
    P: tuple
    tab: tuple
    y: np.ndarray
    clock: np.ndarray
    hist: np.ndarray
    hist_info: np.ndarray
    row: np.ndarray
    out_t: np.ndarray
    out_psi: np.ndarray
    out_hub: np.ndarray
    out_hub_a: np.ndarray
    out_root: np.ndarray
    out_tip: np.ndarray
    out_lam: np.ndarray
    out_y: np.ndarray
    status: np.ndarray
    k_done: np.ndarray
    n_sub: int
    dt_sub: float
    lo: np.ndarray
    hi: np.ndarray
    filt: np.ndarray
    filt_y: np.ndarray
    filt_on: np.ndarray
    loads: np.ndarray


def rate_filter_coefficients(dt: float, cutoff: float = ROTOR_RATE_FILTER_RAD_S) -> np.ndarray:
    """``(p00, p01, p10, p11, g0, g1)``: the exact zero-order-hold discretisation over ``dt`` [s] of
    ``y'' + 2 w y' + w^2 y = w^2 u`` (w = ``cutoff`` [rad/s]): ``[y, y']+ = P [y, y'] + g u``."""
    import scipy.linalg as sla

    w = float(cutoff)
    a = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
    m = np.zeros((3, 3))
    m[:2, :2] = a * dt
    m[1, 2] = w * w * dt
    e = sla.expm(m)
    return np.array([e[0, 0], e[0, 1], e[1, 0], e[1, 1], e[0, 2], e[1, 2]])


@njit(inline="always")
def rate_filter_apply(c, y, on, rates):
    """Filter ``rates`` (3,) in place with coefficients ``c`` (6,) and state ``y`` (3, 2) (value, rate per
    axis): advance over the frame with this input held and return the value at its end. When ``on[0]`` is
    0 the state starts at this input (at rest)."""
    if on[0] == 0:
        for j in range(3):
            y[j, 0] = rates[j]
            y[j, 1] = 0.0
        on[0] = 1
    for j in range(3):
        u = rates[j]
        y0 = c[0] * y[j, 0] + c[1] * y[j, 1] + c[4] * u
        y[j, 1] = c[2] * y[j, 0] + c[3] * y[j, 1] + c[5] * u
        y[j, 0] = y0
        rates[j] = y0


@njit(inline="always")
def mirror_hub_motion(hm):
    """The hub motion (N_HUB_MOTION,) mirrored in the shaft x-z plane, in place: v_y, p, r, a_y, p', r'
    change sign."""
    hm[1] = -hm[1]
    hm[3] = -hm[3]
    hm[5] = -hm[5]
    hm[7] = -hm[7]
    hm[9] = -hm[9]
    hm[11] = -hm[11]


@njit(inline="always")
def mirror_loads(f):
    """Hub loads (6,) mirrored in the shaft x-z plane, in place: Y, L, N change sign."""
    f[1] = -f[1]
    f[3] = -f[3]
    f[5] = -f[5]


@njit(inline="always")
def _rotor_pitch(rs, i, pitch):
    c = rs.chan[i]
    p = rs.pitch[i]
    for j in range(3):
        p[j] = pitch[c[j]] if c[j] >= 0 else 0.0
    return p[0], p[1], p[2]


@njit(inline="always")
def _store_loads(rs, i, end, held, trace, k):
    """The model-frame loads ``end`` and ``held`` (6,) into the rotor's rows (physical frame) and its trace
    row ``k`` (when the trace has one)."""
    lo = rs.loads[i]
    hd = rs.held[i]
    for j in range(6):
        lo[j] = end[j]
        hd[j] = held[j]
    if k < trace.shape[0]:
        tr = trace[k, i]
        for j in range(N_HUB_MOTION):
            tr[j] = rs.hm[i, j]
        for j in range(3):
            tr[N_HUB_MOTION + j] = rs.pitch[i, j]
        tr[N_HUB_MOTION + 3] = rs.omega[i]
        for j in range(6):
            tr[N_HUB_MOTION + 4 + j] = end[j]
    if rs.mirror[i] != 0.0:
        mirror_loads(lo)
        mirror_loads(hd)


@njit(inline="always")
def _step_roms(rs, roms, x, xdot, wind, gust_hub, ap, dt, pitch, trace, k):
    """Step every ROM rotor, coupling centred (module docstring). Returns (code, i)."""
    xm = rs.xw
    for j in range(x.shape[0]):
        xm[j] = x[j] + 0.5 * dt * xdot[j]
    for e in roms:
        i = e.i
        hm = rs.hm[i]
        hub_motion_at(xm, rs.xdot_hub, wind, gust_hub, rs.r_hub[i], rs.shaft[i], ap, hm)
        if rs.mirror[i] != 0.0:
            mirror_hub_motion(hm)
        th0, th1s, th1c = _rotor_pitch(rs, i, pitch)
        st = rom_step(e.m, e.w, e.s, hm, th0, th1s, th1c, rs.omega[i], dt, e.radius, e.tau, e.has_a2,
                      e.loads)
        rs.status[i] = st
        if st < 0:
            return RS_ROM_ERROR, i
        rs.flag[i] = 1 if st > 0 else 0
        _store_loads(rs, i, e.loads, e.s.loads_mean, trace, k)
    return RS_OK, -1


@njit(inline="always")
def _full_inputs_ok(hm, th0, th1s, th1c, lo, hi):
    """(controls ok, hub ok) as ``AeroelasticRotor.check_controls`` / ``check_hub`` (rotor speed constant,
    checked once when the entry is made)."""
    ok_c = True
    vals = (th0, th1s, th1c)
    for j in range(3):
        v = vals[j]
        if not (math.isfinite(v) and lo[j] - 1e-9 <= v <= hi[j] + 1e-9):
            ok_c = False
    ok_h = True
    for j in range(12):
        if not math.isfinite(hm[j]):
            ok_h = False
    for j in (12, 13):
        if not (math.isfinite(hm[j]) and hm[j] > 0.0):
            ok_h = False
    return ok_c, ok_h


@njit(inline="always")
def _step_fulls(rs, fulls, x, xdot, wind, gust_hub, ap, dt, pitch, trace, k):
    """March every full rotor over the frame, coupling by the rate low-pass (module docstring). Returns
    (code, i)."""
    for e in fulls:
        i = e.i
        hm = rs.hm[i]
        hub_motion_at(x, rs.xdot_hub, wind, gust_hub, rs.r_hub[i], rs.shaft[i], ap, hm)
        if rs.mirror[i] != 0.0:
            mirror_hub_motion(hm)
        rate_filter_apply(e.filt, e.filt_y, e.filt_on, hm[3:6])
        th0, th1s, th1c = _rotor_pitch(rs, i, pitch)
        ok_c, ok_h = _full_inputs_ok(hm, th0, th1s, th1c, e.lo, e.hi)
        if not ok_h:
            rs.status[i] = RS_FULL_HUB
            return RS_FULL_HUB, i
        if not ok_c:
            rs.status[i] = RS_FULL_CONTROL
            return RS_FULL_CONTROL, i
        row = e.row[0]
        for j in range(N_HUB_MOTION):
            row[j] = hm[j]
        row[dyn.IN_THETA0] = th0
        row[dyn.IN_THETA1S] = th1s
        row[dyn.IN_THETA1C] = th1c
        row[dyn.IN_OMEGA] = rs.omega[i]
        n = e.n_sub
        kd = dyn.advance(e.P, e.tab, e.y, e.clock, e.row, n, e.dt_sub, 0.0, e.hist, e.hist_info, e.out_t,
                         e.out_psi, e.out_hub, e.out_hub_a, e.out_root, e.out_tip, e.out_lam, e.out_y,
                         e.status)
        e.k_done[0] = kd
        if e.status[0] != dyn.STATUS_OK:
            rs.status[i] = RS_FULL_DIVERGED
            return RS_FULL_DIVERGED, i
        rs.status[i] = 0
        for j in range(6):
            e.loads[j] = e.out_hub[n - 1, j]
        _store_loads(rs, i, e.loads, e.loads, trace, k)
    return RS_OK, -1


@njit(inline="always")
def step_rotors(rs, roms, fulls, x, xdot, wind, gust_hub, ap, dt, pitch, trace, k):
    """Step every rotor of the list over the frame ``k`` of length ``dt`` [s] from the airframe state ``x``
    and its derivative ``xdot`` at the frame start, with the steady wind ``wind`` (3,) NED and the gust
    ``gust_hub`` (3,) body axes [m/s] the rotors see, and the actuator pitches ``pitch`` (n_channels,)
    [rad] of the frame; then sum the held loads about O into ``rs.body`` and the powers into
    ``rs.power``. ``trace`` (n_frames, n_rotors, N_TRACE) receives row ``k`` when it has one (else
    ``(0, n_rotors, N_TRACE)``). Returns ``(RS_OK, -1)`` or the first failure ``(code, i)`` (nothing
    summed then)."""
    xh = rs.xdot_hub
    for j in range(xdot.shape[0]):
        xh[j] = xdot[j]
    xh[S.I_P] = 0.0
    xh[S.I_Q] = 0.0
    xh[S.I_R] = 0.0
    if roms is not None:
        code, i = _step_roms(rs, roms, x, xdot, wind, gust_hub, ap, dt, pitch, trace, k)
        if code != RS_OK:
            return code, i
    if fulls is not None:
        code, i = _step_fulls(rs, fulls, x, xdot, wind, gust_hub, ap, dt, pitch, trace, k)
        if code != RS_OK:
            return code, i
    body = rs.body
    tmp = rs.tmp
    p_held = 0.0
    p_end = 0.0
    for i in range(rs.r_hub.shape[0]):
        shaft_to_body_loads(rs.held[i], rs.shaft[i], rs.r_hub[i], tmp, 0)
        sgn = -1.0 if rs.mirror[i] != 0.0 else 1.0  # the shaft torque in the rotor's own sense
        if i == 0:
            for j in range(6):
                body[j] = tmp[j]
            p_held = sgn * rs.held[i, 5] * rs.omega[i]
            p_end = sgn * rs.loads[i, 5] * rs.omega[i]
        else:
            for j in range(6):
                body[j] += tmp[j]
            p_held += sgn * rs.held[i, 5] * rs.omega[i]
            p_end += sgn * rs.loads[i, 5] * rs.omega[i]
    rs.power[0] = p_held
    rs.power[1] = p_end
    return RS_OK, -1


@njit(inline="always")
def rotor_state_values(rs, roms, fulls, row, cols):
    """The rotors' state channels into the record ``row`` from column ``cols[i]`` of rotor ``i`` (-1: none),
    as the rotor objects' ``state_values()`` (the ROM's ``out_of_envelope`` is a vehicle channel): ROM mu,
    mu_z, wind azimuth [rad], why it is out of its envelope (its status while out, else 0), its thrust
    coefficient and the low-passed one the envelope check uses, then its states; full rotor azimuth of
    blade 1 in [0, 2 pi) [rad], the three Pitt-Peters inflow states (their equivalent of the Peters-He
    states), then the modal amplitudes of every blade."""
    if roms is not None:
        for e in roms:
            c = cols[e.i]
            if c < 0:
                continue
            info = e.s.info
            row[c] = info[INFO_MU]
            row[c + 1] = info[INFO_MU_Z]
            row[c + 2] = info[INFO_BETA]
            row[c + 3] = float(rs.status[e.i]) if rs.flag[e.i] != 0 else 0.0
            row[c + 4] = info[INFO_CT]
            row[c + 5] = info[INFO_CT_SLOW]
            r = e.s.r
            for j in range(r.shape[0]):
                row[c + 6 + j] = r[j]
    if fulls is not None:
        for e in fulls:
            c = cols[e.i]
            if c < 0:
                continue
            row[c] = e.clock[1] % (2 * math.pi)
            nbn = e.P.nb * e.P.n
            il = 2 * nbn
            if e.P.inflow_model == dyn.INFLOW_PETERS_HE:  # the lowest shapes' uniform and linear parts
                for j in range(3):
                    row[c + 1 + j] = e.P.ph_eq_scale[j] * e.y[il + e.P.ph_eq_index[j]]
            else:
                for j in range(3):
                    row[c + 1 + j] = e.y[il + j]
            for j in range(nbn):
                row[c + 4 + j] = e.y[j]

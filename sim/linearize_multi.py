"""Linear models of an aircraft with any number of main rotors (``[[main_rotors]]`` layout) about trim,
with or without the rotors' own states, and the names of their modes.

States ``x = [u w q theta v p phi r]`` (and the tail-rotor inflow ``lam_tr`` with a tail rotor), as for
the Bo-105 (``sim.linearize``); inputs the four inceptors (stick_lat, stick_lon, collective, pedal), which
the control mixing turns into every rotor's pitches (``sim.vehicle``). For rotor i at its hub (position
``r_i``, body-to-shaft ``S_i``) the hub motion is ``h_i = H_i x + Hd_i x'`` and its loads in body axes at
the reference point ``T_i L_i`` with ``T_i = [[S_i^T, 0], [r_i x S_i^T, S_i^T]]`` (the flight kernel's sum,
``sim.core.rotors``). With rotor states z_i (the rotor's
``linear_model``: ``z_i' = A_i z_i + B_i [h_i; c_i]``, ``L_i = C_i z_i + D_i [h_i; c_i]``, ``c_i = M_i u``)

    (I - F_L sum_i T_i Dh_i Hd_i) x' = (F_x + F_L sum_i T_i Dh_i H_i) x + F_L sum_i T_i (C_i z_i + Dc_i M_i u)
                                       + F_t m_t u

and without them (``quasi-static``) the same with ``C_i = 0`` and ``D_i`` the Jacobian of the periodic
mean loads (``sim.linearize.rotor_load_jacobian``). The reduced model residualises every non-rigid state.
For the full aeroelastic rotor the rotor states are its flap, lag (and torsion) modes in multi-blade
coordinates and its inflow (``sim.rotor.mbc``): 15 per rotor of the side-by-side UAV, 38 states in all
with the rigid body, as Mazzeo et al. (Aerospace 11, 927, 2024) build.

Rotor mode names (:func:`name_rotor_modes`): a mode whose participation is more than half in one rotor
kind's states is named by the kind and coordinate with the largest share: ``collective flap``,
``regressive flap``, ``advancing flap`` (of the two cyclic flap pairs the lower and the higher frequency),
the same for ``lag`` and ``torsion``, ``differential ...`` (even blade numbers), ``cyclic lag`` when the
rotating lag roots are real (an overdamped lag damper: each gives one pair at sigma +- i Omega, with no
advancing and regressing branches), and ``inflow`` (``uniform`` for lambda0, ``harmonic`` for
lambda_s, lambda_c). ``rotor`` says whose it is: the rotor's name, or for two rotors sharing it within a
factor of 3 ``symmetric`` (the same motion in each rotor's own coordinates: the mirror-image motion,
coupling with heave and pitch) or ``antisymmetric`` (opposite: coupling with roll and yaw).
"""

from __future__ import annotations

import numpy as np

from sim.airframe import hub_motion_array, rotor_loads_body
from sim.config.aircraft import INCEPTORS
from sim.conventions import KT
from sim.core import state as S
from sim.linearize import (
    _AF_STEPS,
    DEFAULT_ROTOR_STEPS,
    STATES,
    LinearModel,
    _hub12,
    _hub_motion,
    _jac,
    _x9_of,
    airframe_jacobians,
    modes_of,
    residualise,
    rotor_load_jacobian,
)
from sim.rotor.mbc import coordinate_of

__all__ = ["linearize_multi", "name_rotor_modes", "load_transform"]


def load_transform(S_: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(6, 6) the linear map from loads in shaft axes at a hub (axes ``S_``, at ``r``) to body axes about
    the reference point: the columns of :func:`sim.airframe.rotor_loads_body` (the flight kernel's sum)."""
    return np.column_stack([rotor_loads_body([e], [r], [S_]) for e in np.eye(6)])


def _hub_jacobians(ap, trim, r, S_):
    x0 = _x9_of(trim)
    z9 = np.zeros(9)
    Hx = _jac(lambda x: _hub12(ap, trim, x, z9, r, S_), x0, _AF_STEPS)
    Hxd = _jac(lambda xd: _hub12(ap, trim, x0, xd, r, S_), z9, np.full(9, 1e-3))
    return Hx, Hxd


def linearize_multi(cfg, vehicle, trim, *, rotor_states: bool = False, steps=None, check: bool = True,
                    periodic_tol: float = 1e-8, prefixes=None) -> LinearModel:
    """The linear model of the aircraft of ``vehicle`` (:class:`sim.vehicle.Vehicle`) about ``trim``
    (:class:`sim.trim.aircraft.MultiRotorTrim`), module docstring. ``rotor_states``: keep every rotor's
    states (each rotor needs ``linear_model``; the full rotor: wrap it in ``sim.rotor.mbc.MultiBladeRotor``);
    ``check``: the rotor Jacobians again with half the steps and the eigenvalue change reported."""
    from sim.linearize import RotorLinearError, _convergence

    veh = vehicle
    ap = veh.ap
    has_tail = veh.tail_row is not None
    nx = 9 if has_tail else 8
    u0 = np.asarray(trim.inceptors, float)
    loads0 = np.asarray(trim.hub_loads, float)
    _, tail0 = veh.pitches(u0)
    Fx9, FL9, Ft9, _, _ = airframe_jacobians(ap, trim, loads0=loads0, th0t=tail0)
    Fx, FL, Ft = Fx9[:nx, :nx], FL9[:nx], Ft9[:nx]
    m_tail = veh.matrix[veh.tail_row] if has_tail else np.zeros(len(INCEPTORS))
    steps = DEFAULT_ROTOR_STEPS.copy() if steps is None else np.asarray(steps, float)
    prefixes = prefixes or [f"{pl.name}_" for pl in veh.places]
    ctl, _ = veh.rotor_controls(u0)
    parts = []
    for i, (rot, pl) in enumerate(zip(veh.rotors, veh.places, strict=True)):
        Hx, Hxd = _hub_jacobians(ap, trim, pl.r, pl.S)
        hub14 = hub_motion_array(ap, trim.state, np.zeros(S.N_STATE), r_hub=pl.r, shaft=pl.S)
        h0, rho, a = hub14[:12].copy(), float(hub14[12]), float(hub14[13])
        Mi = veh.matrix[pl.rows]  # (3, 4): the pitches of rotor i from the inceptors
        T = load_transform(pl.S, pl.r) if veh.multi else np.eye(6)
        parts.append(dict(rot=rot, Hx=Hx[:, :nx], Hxd=Hxd[:, :nx], h0=h0, rho=rho, a=a, M=Mi, T=T,
                          c=ctl[i]))
        if rotor_states and not hasattr(rot, "linear_model"):
            raise RotorLinearError(f"main rotor {pl.name!r} ({type(rot).__name__}) offers no linear state "
                                   f"model; wrap the full rotor in sim.rotor.mbc.MultiBladeRotor or use the "
                                   f"ROM")

    def rotor_mats(p, scale):
        if rotor_states:
            kw = {"step_scale": scale} if scale != 1.0 else {}
            hub = _hub_motion(p["h0"], p["rho"], p["a"])
            return tuple(np.asarray(m, float) for m in p["rot"].linear_model(hub, p["c"], **kw))
        st = trim.rotor_states[parts.index(p)] if trim.rotor_states else None
        J = rotor_load_jacobian(p["rot"], p["h0"], p["c"], p["rho"], p["a"], scale * steps, rotor_state=st,
                                periodic_tol=periodic_tol)
        return np.zeros((0, 0)), np.zeros((0, 15)), np.zeros((6, 0)), J

    def assemble(mats):
        Mlhs = np.eye(nx)
        Ax = Fx.copy()
        Bu = Ft @ m_tail[None, :]
        nzs = [m[0].shape[0] for m in mats]
        nz = sum(nzs)
        Az = np.zeros((nx, nz))
        off = np.cumsum([0] + nzs)
        for p, (Ar, _, Cr, Dr), o in zip(parts, mats, off[:-1], strict=True):
            G = FL @ p["T"]
            Dh, Dc = Dr[:, :12], Dr[:, 12:]
            Mlhs -= G @ Dh @ p["Hxd"]
            Ax += G @ Dh @ p["Hx"]
            Bu += G @ Dc @ p["M"]
            Az[:, o:o + Ar.shape[0]] = G @ Cr
        Minv = np.linalg.inv(Mlhs)
        Ax, Az, Bu = Minv @ Ax, Minv @ Az, Minv @ Bu
        A = np.zeros((nx + nz, nx + nz))
        B = np.zeros((nx + nz, len(INCEPTORS)))
        A[:nx, :nx], A[:nx, nx:], B[:nx] = Ax, Az, Bu
        for p, (Ar, Br, _, _), o in zip(parts, mats, off[:-1], strict=True):
            sl = slice(nx + o, nx + o + Ar.shape[0])
            Bh, Bc = Br[:, :12], Br[:, 12:]
            # z' = Ar z + Bh (H x + Hd x') + Bc M u, with x' from the rows above
            A[sl, :nx] = Bh @ p["Hx"] + Bh @ p["Hxd"] @ Ax
            A[sl, nx:] = Bh @ p["Hxd"] @ Az
            A[sl, sl] += Ar
            B[sl] = Bc @ p["M"] + Bh @ p["Hxd"] @ Bu
        return A, B

    mats = [rotor_mats(p, 1.0) for p in parts]
    A, B = assemble(mats)
    names = list(STATES) + (["lam_tr"] if has_tail else [])
    if rotor_states:
        for p, pre, m in zip(parts, prefixes, mats, strict=True):
            zn = getattr(p["rot"], "linear_state_names", None) or [f"rotor_{k}" for k in range(m[0].shape[0])]
            names += [n if n.startswith(pre) else pre + n for n in zn]
    convergence = {}
    if check:
        A2, B2 = assemble([rotor_mats(p, 0.5) for p in parts])
        convergence = _convergence(residualise(A, B, range(8), range(8, A.shape[0]))[0],
                                   residualise(A2, B2, range(8), range(8, A.shape[0]))[0], B, B2)
    Ared, Bred = residualise(A, B, range(8), range(8, A.shape[0]))
    speed_kn = trim.condition.speed / KT
    modes = modes_of(Ared, STATES, speed_kn)
    full_modes = name_full_modes(A, names, modes, [pl.name for pl in veh.places], prefixes, veh)
    return LinearModel(full=_ss(A, B, names), reduced=_ss(Ared, Bred, list(STATES)), modes=modes,
                       full_modes=full_modes, method="rotor-states" if rotor_states else "quasi-static",
                       trim=trim, speed_kn=speed_kn, convergence=convergence,
                       rotor_jacobian=None if rotor_states else np.array([m[3] for m in mats]), steps=steps)


def _ss(A, B, states):
    import control as ct

    n = len(states)
    return ct.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])), states=list(states), inputs=list(INCEPTORS),
                 outputs=list(states))


def name_full_modes(A, names, reduced_modes, rotor_names, prefixes, vehicle=None) -> list:
    """Named modes of the full model: rigid-body modes by their correspondence with the reduced model's
    (``sim.linearize.full_modes_of``), rotor modes by :func:`name_rotor_modes`."""
    from sim.linearize import full_modes_of

    modes = full_modes_of(A, names, reduced_modes)
    lam, V = np.linalg.eig(A)
    rotor = name_rotor_modes(lam, V, names, rotor_names, prefixes,
                             omega=None if vehicle is None else [pl.omega for pl in vehicle.places])
    out = []
    for m in modes:
        r = rotor.get(m.index)
        if r is not None:
            m.name, m.rotor = r
        out.append(m)
    return out


def name_rotor_modes(lam, V, names, rotor_names, prefixes, omega=None) -> dict:
    """{mode index: (name, rotor)} for the modes carried by rotor states (module docstring)."""
    n = len(lam)
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    P = P / np.maximum(P.sum(axis=0, keepdims=True), 1e-300)
    groups = {}  # state index -> (rotor, kind, coord)
    for k, nm in enumerate(names):
        for rname, pre in zip(rotor_names, prefixes, strict=True):
            if nm.startswith(pre):
                base = nm[len(pre):]
                c = coordinate_of(base)
                if c is not None:
                    groups[k] = (rname, c[0], c[1])
                elif base.startswith("lambda"):
                    groups[k] = (rname, "inflow", "uniform" if base == "lambda0" else "harmonic")
    out = {}
    cand = []
    for i in range(n):
        if lam[i].imag < -1e-9 * max(1.0, abs(lam[i])):
            continue
        share = {}  # (rotor, kind, coordinate) -> participation
        for k, g in groups.items():
            share[g] = share.get(g, 0.0) + P[k, i]
        if sum(share.values()) < 0.5:
            continue
        by_kind = {}  # (kind, coordinate class) -> participation, over the rotors
        for (_, kind, coord), v in share.items():
            key = (kind, coord if coord in ("0", "d", "uniform", "harmonic") else "cyclic")
            by_kind[key] = by_kind.get(key, 0.0) + v
        kind, coord = max(by_kind, key=by_kind.get)
        per_rotor = {}
        for (rname, k_, _), v in share.items():
            if k_ == kind:
                per_rotor[rname] = per_rotor.get(rname, 0.0) + v
        cand.append((i, kind, coord, per_rotor))
    # cyclic modes: regressive / advancing by frequency within each (kind, rotor attribution)
    for i, kind, coord, per_rotor in cand:
        who = _attribution(i, V, names, groups, per_rotor, kind)
        if kind == "inflow":
            out[i] = (f"inflow, {coord}", who)
        elif coord == "0":
            out[i] = (f"collective {kind}", who)
        elif coord == "d":
            out[i] = (f"differential {kind}", who)
        else:
            out[i] = (f"cyclic {kind}", who)
    _regressive_advancing(out, lam, omega)
    return out


def _attribution(i, V, names, groups, per_rotor, kind) -> str:
    """The rotor a mode belongs to, or symmetric / antisymmetric for two rotors sharing it."""
    ranked = sorted(per_rotor.items(), key=lambda kv: -kv[1])
    if len(ranked) == 1 or ranked[1][1] < ranked[0][1] / 3.0:
        return ranked[0][0]
    a, b = ranked[0][0], ranked[1][0]
    # the same coordinate in each rotor's own azimuth: equal -> the mirror-image (symmetric) motion
    va, vb = {}, {}
    for k, (rname, k_, _) in groups.items():
        if k_ != kind:
            continue
        key = names[k].split("_", 1)[1]
        if rname == a:
            va[key] = V[k, i]
        elif rname == b:
            vb[key] = V[k, i]
    common = [key for key in va if key in vb]
    x = np.array([va[key] for key in common])
    y = np.array([vb[key] for key in common])
    s = np.vdot(x, y)
    return "symmetric" if s.real >= 0 else "antisymmetric"


def _regressive_advancing(out: dict, lam, omega) -> None:
    """Rename the ``cyclic`` modes of each (kind, rotor): with two pairs of distinct frequency the lower is
    ``regressive``, the higher ``advancing``; pairs at the same frequency (the real rotating roots of an
    overdamped lag) stay ``cyclic``."""
    groups = {}
    for i, (name, who) in out.items():
        if name.startswith("cyclic "):
            groups.setdefault((name, who), []).append(i)
    for (name, who), idx in groups.items():
        kind = name.split(" ", 1)[1]
        idx = sorted(idx, key=lambda j: abs(lam[j].imag))
        if len(idx) < 2:
            continue
        lo, hi = abs(lam[idx[0]].imag), abs(lam[idx[-1]].imag)
        if hi - lo < 0.2 * max(hi, 1e-9):
            continue
        out[idx[0]] = (f"regressive {kind}", who)
        out[idx[-1]] = (f"advancing {kind}", who)

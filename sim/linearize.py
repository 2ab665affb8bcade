"""Numerical linearization of the helicopter about trim, modes and participation factors.

State and control order (Padfield, *Helicopter Flight Dynamics*, 2nd ed., 2007, Sec. 4.3, Eq. 4.43)::

    x = [u w q theta v p phi r]    (m/s, m/s, rad/s, rad, m/s, rad/s, rad, rad/s)
    u = [theta0 theta1s theta1c theta0_tail]   (rad)

``u, v, w`` are body-axis velocities relative to the earth (no wind), ``p, q, r`` body rates, ``phi,
theta`` Euler angles (3-2-1). The heading ``psi`` and the position are left out as in Padfield's 8-state
model: without wind they do not feed back into the forces (altitude only through the density, neglected),
so they would only add zero eigenvalues. The gain design (:mod:`sim.gains`) appends the heading and the
altitude kinematics itself.

Two rotor treatments, chosen by what the rotor offers:

* **quasi-static** (any rotor of the contract, e.g. the full aeroelastic rotor): the rotor states are
  residualised, the classical reduction. The main-rotor hub loads are the revolution means of the
  periodic steady state (``rotor.periodic_mean``) at the perturbed hub motion and controls. The
  expensive part is the 6 x 15 Jacobian of the hub loads with respect to the 12 hub-motion components
  (shaft-axes velocity, angular velocity, specific force, angular acceleration) and the 3 blade pitches,
  by central differences; the airframe (``sim.core.airframe``) and the hub kinematics are cheap and are
  differenced directly. The blades' mass is not part of the airframe rigid body (``sim.airframe``
  docstring): their inertia enters through the hub loads' dependence on the hub linear acceleration,
  which depends on the state derivative; their rotational inertia is in the rigid body and the rotor,
  as in the flight loop, gets no angular acceleration. The model is therefore implicit,
  ``E xdot = A' x + B' u`` with ``E = I - F_L L_h H_xdot``, and is solved for ``xdot``.
  ``.full`` has 9 states (the 8 above plus the tail-rotor inflow ``lam_tr``) and, for a time-marching
  rotor, the 6 of the loop's low-pass of the body rates it is given (``sim.loop.RotorRateFilter``,
  :data:`RATE_FILTER_STATES`); ``.reduced`` the 8 with those residualised too (the filter's steady gain
  is 1, so it leaves the reduced model unchanged).
* **rotor states** (a rotor with ``linear_model(hub, controls) -> (A, B, C, D)``, e.g. the ROM): the rotor's
  own linear dynamics ``z' = A z + B [h; c]``, ``dL = C z + D [h; c]`` (``h`` the 12 hub-motion
  components in the order of :data:`HUB_COMPONENTS`, ``c`` the 3 blade pitches) are appended:
  ``.full`` = 8 rigid-body + tail-rotor inflow + rotor states, ``.reduced`` its quasi-static reduction
  (all non-rigid states residualised). A rotor whose loads also depend on the blade-pitch RATES
  (``control_rate_feedthrough(hub, controls) -> E`` (6, 3), the ROM's A1 terms on the pitches) makes the
  model ``X' = A X + B u + G u'``; the state ``X~ = X - G u`` takes it to the standard form
  ``X~' = A X~ + (B + A G) u``, ``X = X~ + G u``: the ``StateSpace`` objects then have the feedthrough
  ``D = G`` (their outputs are the physical states; a step of a blade pitch moves the states at once,
  by the impulse of the pitch-rate loads).

Convergence check: the rotor Jacobian is computed with the perturbation sizes ``steps`` and with half of
them; :attr:`LinearModel.convergence` reports the relative change of every eigenvalue (matched by
assignment) between the two.

Mode names (:func:`name_modes`; the full model's modes take the names of the reduced model's modes they
correspond to, :func:`full_modes_of`), from the participation factors ``p_ki = |v_ki w_ik|`` (right and left
eigenvectors, normalised to sum 1 per mode; Perez-Arriaga et al., IEEE Trans. PAS-101, 1982; they are
independent of the state units):

1. a mode in which non-rigid states (tail-rotor inflow, rotor, inflow) take more than half of the
   participation is "tail-rotor inflow", "rotor inflow" (states named ``lam*``/``inflow*``) or
   "rotor (<dominant state>)";
2. a rigid-body mode is longitudinal when u, w, q, theta take more participation than v, p, phi, r, else
   lateral;
3. an oscillatory rigid-body pair in which p and q each take at least 0.25 is the
   "roll-pitch subsidence (coupled)" (the roll and pitch subsidences merged by the hingeless rotor's
   cross-coupling, found at 80 kn and above with the quasi-static Bo-105 model);
   otherwise the lowest-frequency longitudinal pair is the "phugoid", other longitudinal pairs
   "short period"; the lowest-frequency lateral pair is the "Dutch roll" at 15 kn and above and the
   "lateral phugoid" (the hover sway-roll oscillation) below, other lateral pairs "lateral oscillation";
4. real: "roll subsidence" is the lateral real mode with the largest participation of p, "heave
   subsidence" the longitudinal one with the largest w, "pitch subsidence" the longitudinal one with the
   largest q (each assigned once, in that order, and only to a mode in which that state takes at least
   0.25) — a name identifies the mode, its stability is in ``Mode.stable`` (at 120 kn the Bo-105 model's
   "heave subsidence" is unstable: M_w > 0 couples it with pitch); a remaining lateral real mode is the
   "spiral" at 15 kn and above, the "yaw subsidence" below; when there is no phugoid pair, a remaining
   longitudinal real mode in which u and theta take at least half of the longitudinal (u, w, q,
   theta) participation is a "phugoid (aperiodic)" (found at 120 kn, the two real modes of the split
   phugoid); any other real mode is "<longitudinal|lateral> subsidence (<dominant state>)".
"""

from __future__ import annotations

import inspect
import json
import math
from dataclasses import dataclass, field

import numpy as np

from sim.airframe import airframe_params, derivs, hub_motion_array
from sim.conventions import KT, euler_to_quat
from sim.core import state as S
from sim.rotor.contract import HubMotion, RotorControls

__all__ = [
    "STATES", "STATE_UNITS", "INPUTS", "INPUT_UNITS", "HUB_COMPONENTS", "DEFAULT_ROTOR_STEPS",
    "Mode", "LinearModel", "RotorLinearError", "linearize_vehicle", "linearize_at", "rotor_load_jacobian",
    "residualise", "participation", "name_modes", "modes_of", "full_modes_of", "match_eigenvalues",
    "RATE_FILTER_STATES",
]

STATES = ("u", "w", "q", "theta", "v", "p", "phi", "r")
STATE_UNITS = ("m/s", "m/s", "rad/s", "rad", "m/s", "rad/s", "rad", "rad/s")
INPUTS = ("theta0", "theta1s", "theta1c", "theta0_tail")
INPUT_UNITS = ("rad",) * 4
_X9 = STATES + ("lam_tr",)
HUB_COMPONENTS = ("vel_x", "vel_y", "vel_z", "p_s", "q_s", "r_s", "acc_x", "acc_y", "acc_z",
                  "dp_s", "dq_s", "dr_s")
"""The hub-motion components (shaft axes) the rotor loads are differentiated with respect to."""

DEFAULT_ROTOR_STEPS = np.array([0.25, 0.25, 0.25,          # hub velocity [m/s]
                                0.01, 0.01, 0.01,          # angular velocity [rad/s]
                                0.1, 0.1, 0.1,             # specific force [m/s^2]
                                0.05, 0.05, 0.05,          # angular acceleration [rad/s^2]
                                math.radians(0.1), math.radians(0.1), math.radians(0.1)])  # pitches [rad]
"""Central-difference half-steps of the rotor-load Jacobian, per variable (hub components, then theta0,
theta1s, theta1c). Small against the trim values, large against the periodic-state tolerance."""

COUPLED_ROLL_PITCH = "roll-pitch subsidence (coupled)"
"""Name of the fast oscillatory pair into which roll and pitch subsidence merge when p and q both take
at least a quarter of the participation (strong rotor cross-coupling L_q, M_p)."""

_LON = (0, 1, 2, 3)
_LAT = (4, 5, 6, 7)


class RotorLinearError(ValueError):
    """The rotor offers no linear state model (``linear_model``) but one was asked for."""


# ----------------------------------------------------------------------------------------------------
# airframe around the trim point
# ----------------------------------------------------------------------------------------------------
def _packed(trim, xa) -> np.ndarray:
    """Packed airframe state from the 9-state perturbation vector ``xa`` (absolute values)."""
    st = np.array(trim.state, dtype=float)
    u, w, q, th, v, p, ph, r, lam = xa
    st[S.I_U], st[S.I_V], st[S.I_W] = u, v, w
    st[S.I_P], st[S.I_Q], st[S.I_R] = p, q, r
    st[S.QUAT] = euler_to_quat(ph, th, trim.psi)
    st[S.I_LAM_TR] = lam
    return st


def _x9_of(trim) -> np.ndarray:
    st = trim.state
    return np.array([st[S.I_U], st[S.I_W], st[S.I_Q], trim.theta, st[S.I_V], st[S.I_P], trim.phi, st[S.I_R],
                     st[S.I_LAM_TR]])


def _airframe_f(ap, trim, xa, loads, th0t) -> np.ndarray:
    """d(xa)/dt: the airframe kernel plus the Euler-angle kinematics (Padfield Eq. 3.43)."""
    xd, _ = derivs(ap, _packed(trim, xa), loads, th0t)
    _, _, q, th, _, p, ph, r, _ = xa
    phidot = p + math.tan(th) * (q * math.sin(ph) + r * math.cos(ph))
    thdot = q * math.cos(ph) - r * math.sin(ph)
    return np.array([xd[S.I_U], xd[S.I_W], xd[S.I_Q], thdot, xd[S.I_V], xd[S.I_P], phidot, xd[S.I_R],
                     xd[S.I_LAM_TR]])


def _hub12(ap, trim, xa, xad) -> np.ndarray:
    """The 12 hub-motion components at the state ``xa`` with state derivative ``xad``."""
    st = _packed(trim, xa)
    xd = np.zeros(S.N_STATE)
    # as in the flight loop (sim/loop.py): the rotor gets the hub motion WITHOUT the angular acceleration,
    # the blades' rotational inertia being part of the rigid body (sim/airframe.py)
    xd[S.I_U], xd[S.I_W] = xad[0], xad[1]
    xd[S.I_V] = xad[4]
    return hub_motion_array(ap, st, xd)[:12]


def _hub_motion(h12, rho, a) -> HubMotion:
    return HubMotion(vel=h12[0:3].copy(), omega_b=h12[3:6].copy(), acc=h12[6:9].copy(),
                     alpha=h12[9:12].copy(),
                     rho=float(rho), a=float(a))


def _jac(fun, x0, steps) -> np.ndarray:
    """Central-difference Jacobian of ``fun`` at ``x0``."""
    cols = []
    for i, h in enumerate(steps):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += h
        xm[i] -= h
        cols.append((fun(xp) - fun(xm)) / (2 * h))
    return np.array(cols).T


_AF_STEPS = np.array([1e-3, 1e-3, 1e-5, 1e-6, 1e-3, 1e-5, 1e-6, 1e-5, 1e-6])


def airframe_jacobians(ap, trim, loads0=None, th0t=None):
    """Cheap Jacobians at trim: ``Fx`` (9x9), ``FL`` (9x6), ``Ft`` (9x1) of the airframe derivative, and
    ``Hx`` (12x9), ``Hxd`` (12x9) of the hub motion."""
    x0 = _x9_of(trim)
    L0 = np.asarray(trim.hub_loads if loads0 is None else loads0, dtype=float)
    t0 = float(trim.controls[3] if th0t is None else th0t)
    Fx = _jac(lambda x: _airframe_f(ap, trim, x, L0, t0), x0, _AF_STEPS)
    FL = _jac(lambda L: _airframe_f(ap, trim, x0, L, t0), L0.copy(), np.array([10.0, 10, 10, 10, 10, 10]))
    Ft = _jac(lambda t: _airframe_f(ap, trim, x0, L0, t[0]), np.array([t0]), np.array([1e-5]))
    z9 = np.zeros(9)
    Hx = _jac(lambda x: _hub12(ap, trim, x, z9), x0, _AF_STEPS)
    Hxd = _jac(lambda xd: _hub12(ap, trim, x0, xd), z9, np.full(9, 1e-3))
    return Fx, FL, Ft, Hx, Hxd


# ----------------------------------------------------------------------------------------------------
# the rotor
# ----------------------------------------------------------------------------------------------------
def _pm_kwargs(rotor, periodic_tol):
    params = inspect.signature(rotor.periodic_mean).parameters
    return {"tol": periodic_tol, "per_tol": 2e-5} if "per_tol" in params else {}


def rotor_load_jacobian(rotor, hub0: np.ndarray, controls0: RotorControls, rho: float, a: float,
                        steps=DEFAULT_ROTOR_STEPS, rotor_state=None,
                        periodic_tol: float = 1e-8) -> np.ndarray:
    """(6, 15) Jacobian of the periodic-mean hub loads with respect to the 12 hub-motion components
    (:data:`HUB_COMPONENTS`) and (theta0, theta1s, theta1c), by central differences with half-steps
    ``steps`` (15,). Every evaluation starts from ``rotor_state`` (the trim's periodic state) when the
    rotor supports ``set_state``, so the result does not depend on the evaluation order."""
    steps = np.asarray(steps, dtype=float)
    if steps.shape != (15,) or not np.all(steps > 0):
        raise ValueError(f"rotor_load_jacobian: steps must be 15 positive numbers, got {steps}")
    kw = _pm_kwargs(rotor, periodic_tol)
    c0 = np.array([controls0.theta0, controls0.theta1s, controls0.theta1c])
    omega = controls0.omega

    def loads(v):
        if rotor_state is not None and hasattr(rotor, "set_state"):
            rotor.set_state(rotor_state)
        return np.asarray(rotor.periodic_mean(_hub_motion(v[:12], rho, a),
                                              RotorControls(float(v[12]), float(v[13]), float(v[14]), omega),
                                              **kw), dtype=float)

    J = _jac(loads, np.concatenate([hub0, c0]), steps)
    if rotor_state is not None and hasattr(rotor, "set_state"):
        rotor.set_state(rotor_state)
    return J


# ----------------------------------------------------------------------------------------------------
# linear algebra
# ----------------------------------------------------------------------------------------------------
def residualise(A, B, keep, fast):
    """Quasi-static reduction: set the derivatives of the ``fast`` states to zero and eliminate them,
    ``A_r = A_kk - A_kf A_ff^-1 A_fk``, ``B_r = B_k - A_kf A_ff^-1 B_f``."""
    keep, fast = list(keep), list(fast)
    A, B = np.asarray(A, float), np.asarray(B, float)
    if not fast:
        return A[np.ix_(keep, keep)].copy(), B[keep].copy()
    Aff = A[np.ix_(fast, fast)]
    X = np.linalg.solve(Aff, np.hstack([A[np.ix_(fast, keep)], B[fast]]))
    nk = len(keep)
    Akf = A[np.ix_(keep, fast)]
    return A[np.ix_(keep, keep)] - Akf @ X[:, :nk], B[keep] - Akf @ X[:, nk:]


def participation(A) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and participation factors ``P[k, i] = |v_ki w_ik|`` normalised per mode (columns sum
    to 1): the share of state k in mode i."""
    lam, V = np.linalg.eig(np.asarray(A, float))
    W = np.linalg.inv(V)
    P = np.abs(V * W.T)
    P = P / np.maximum(P.sum(axis=0, keepdims=True), 1e-300)
    return lam, P


def match_eigenvalues(a, b) -> np.ndarray:
    """Indices ``j[i]`` so that ``b[j[i]]`` is the eigenvalue of ``b`` matched to ``a[i]`` (minimum total
    distance assignment)."""
    from scipy.optimize import linear_sum_assignment

    a, b = np.asarray(a), np.asarray(b)
    cost = np.abs(a[:, None] - b[None, :])
    _, j = linear_sum_assignment(cost)
    return j


@dataclass
class Mode:
    """One mode: ``name``, ``eigenvalue`` (complex, the one with im >= 0 of a pair), ``damping`` ratio,
    ``frequency`` (undamped natural frequency |lambda| [rad/s]), ``participation`` {state: share},
    ``index`` into the eigenvalue array."""

    name: str
    eigenvalue: complex
    damping: float
    frequency: float
    participation: dict
    index: int = 0

    @property
    def oscillatory(self) -> bool:
        return abs(self.eigenvalue.imag) > 1e-9

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0

    def as_dict(self) -> dict:
        lam = self.eigenvalue
        d = {"name": self.name, "eigenvalue": [float(lam.real), float(lam.imag)],
             "damping_ratio": self.damping,
             "frequency_rad_s": self.frequency, "stable": bool(self.stable),
             "participation": {k: float(v) for k, v in self.participation.items()}}
        if self.oscillatory:
            d["period_s"] = 2 * math.pi / abs(lam.imag)
        elif abs(lam.real) > 1e-12:
            d["time_constant_s"] = -1.0 / lam.real
        return d


def name_modes(lam, P, state_names, speed_kn: float) -> list[Mode]:
    """Named modes (module docstring, "Mode names") from eigenvalues ``lam`` and participation ``P``
    (states x modes) of a model whose first 8 states are :data:`STATES`."""
    names = list(state_names)
    n = len(lam)
    fwd = speed_kn >= 15.0
    # one representative per complex pair (im >= 0)
    idx = [i for i in range(n) if lam[i].imag >= -1e-12 * max(1.0, abs(lam[i]))]
    seen = []
    reps = []
    for i in idx:
        if lam[i].imag > 1e-9 and any(abs(lam[i] - lam[j]) < 1e-9 * max(1.0, abs(lam[i])) for j in seen):
            continue
        seen.append(i)
        reps.append(i)
    label: dict[int, str] = {}

    def part(i, k):
        return P[k, i] if not lam[i].imag else P[k, i] + P[k, _conj_index(lam, i)]

    rigid_modes = []
    for i in reps:
        share_rigid = float(sum(P[k, i] for k in range(min(8, len(names)))))
        if share_rigid < 0.5:
            extra = [k for k in range(8, len(names))]
            kdom = max(extra, key=lambda k: P[k, i])
            label[i] = _non_rigid_name(names[kdom])
        else:
            rigid_modes.append(i)
    ip, iq = names.index("p"), names.index("q")
    for i in rigid_modes:  # roll and pitch subsidence merged into one fast pair by the rotor's cross-coupling
        if lam[i].imag > 1e-9 and P[ip, i] >= 0.25 and P[iq, i] >= 0.25:
            label[i] = COUPLED_ROLL_PITCH
    rigid_modes = [i for i in rigid_modes if i not in label]
    lon = [i for i in rigid_modes if sum(P[k, i] for k in _LON) >= sum(P[k, i] for k in _LAT)]
    lat = [i for i in rigid_modes if i not in lon]
    for group, first, other in ((lon, "phugoid", "short period"),
                                (lat, "Dutch roll" if fwd else "lateral phugoid", "lateral oscillation")):
        osc = sorted((i for i in group if lam[i].imag > 1e-9), key=lambda i: abs(lam[i]))
        for j, i in enumerate(osc):
            label[i] = first if j == 0 else other
    real_lon = [i for i in lon if i not in label]
    real_lat = [i for i in lat if i not in label]
    for pool, nm, key in ((real_lat, "roll subsidence", "p"), (real_lon, "heave subsidence", "w"),
                          (real_lon, "pitch subsidence", "q")):
        k = names.index(key)
        free = [i for i in pool if i not in label and P[k, i] >= 0.25]
        if free:
            label[max(free, key=lambda i: P[k, i])] = nm
    free = sorted((i for i in real_lat if i not in label), key=lambda i: abs(lam[i]))
    if free:
        label[free[0]] = "spiral" if fwd else "yaw subsidence"
    if "phugoid" not in label.values():  # the phugoid split into two real modes (speed and pitch attitude)
        iu, ith = names.index("u"), names.index("theta")
        for i in real_lon:  # u and theta take half of the mode's longitudinal participation
            if i not in label and P[iu, i] + P[ith, i] >= 0.5 * sum(P[k, i] for k in _LON):
                label[i] = "phugoid (aperiodic)"
    for i in reps:
        if i not in label:
            kdom = max(range(8), key=lambda k: P[k, i])
            grp = "longitudinal" if i in lon else "lateral"
            label[i] = f"{grp} subsidence ({names[kdom]})"
    modes = []
    for i in reps:
        lam_i = complex(lam[i])
        wn = abs(lam_i)
        zeta = -lam_i.real / wn if wn > 0 else 1.0
        share = {names[k]: float(part(i, k) / (2.0 if lam_i.imag else 1.0)) for k in range(len(names))}
        modes.append(Mode(label[i], lam_i, float(zeta), float(wn), share, i))
    modes.sort(key=lambda m: (-m.frequency))
    return modes


def _conj_index(lam, i):
    c = np.conj(lam[i])
    return int(np.argmin(np.abs(lam - c)))


def modes_of(A, state_names, speed_kn) -> list[Mode]:
    lam, P = participation(A)
    return name_modes(lam, P, state_names, speed_kn)


def _non_rigid_name(nm: str) -> str:
    if nm == "lam_tr":
        return "tail-rotor inflow"
    if nm.startswith("rate_filter"):
        return "rotor rate filter"
    if nm.startswith("lam") or nm.startswith("inflow"):
        return "rotor inflow"
    return f"rotor ({nm})"


def full_modes_of(A, state_names, reduced_modes) -> list[Mode]:
    """Named modes of a full model (rigid body + rotor/inflow/filter states) by their correspondence with
    the named modes of its quasi-static reduction: each reduced eigenvalue is matched to one of the full
    model (minimum total relative distance, :func:`match_eigenvalues` scaled by max(|lambda|, 0.05)) and
    that mode takes the reduced mode's name; the others are named by the non-rigid state with the largest
    participation (module docstring, rule 1). Participation alone cannot tell them apart when the rotor
    has many states (the ROM's 99), which all follow the rigid-body motion quasi-statically and together
    take most of the participation of every slow mode."""
    from scipy.optimize import linear_sum_assignment

    lam, P = participation(A)
    names = list(state_names)
    red = []
    for m in reduced_modes:  # both eigenvalues of a pair
        red.append((m.eigenvalue, m.name))
        if m.oscillatory:
            red.append((np.conj(m.eigenvalue), m.name))
    rv = np.array([v for v, _ in red])
    cost = np.abs(rv[:, None] - lam[None, :]) / np.maximum(np.abs(rv[:, None]), 0.05)
    ri, fj = linear_sum_assignment(cost)
    label = {int(j): red[i][1] for i, j in zip(ri, fj, strict=True)}
    for j in [j for j in label if lam[j].imag < -1e-12 * max(1.0, abs(lam[j]))]:
        c = _conj_index(lam, j)  # a real reduced mode matched to one of a pair: the pair takes the name
        name = label.pop(j)
        label.setdefault(c, name)
    modes = []
    for i in range(len(lam)):
        if lam[i].imag < -1e-12 * max(1.0, abs(lam[i])):
            continue
        if i in label:
            nm = label[i]
        else:
            extra = range(8, len(names))
            nm = _non_rigid_name(names[max(extra, key=lambda k: P[k, i])]) if len(names) > 8 else "unmatched"
        lam_i = complex(lam[i])
        wn = abs(lam_i)
        zeta = -lam_i.real / wn if wn > 0 else 1.0
        conj = _conj_index(lam, i) if lam_i.imag > 1e-9 else None
        share = {names[k]: float((P[k, i] + (P[k, conj] if conj is not None else 0.0))
                                 / (2.0 if conj is not None else 1.0)) for k in range(len(names))}
        modes.append(Mode(nm, lam_i, float(zeta), float(wn), share, i))
    modes.sort(key=lambda m: (-m.frequency))
    return modes


# ----------------------------------------------------------------------------------------------------
# the linear model
# ----------------------------------------------------------------------------------------------------
@dataclass
class LinearModel:
    """A linearization about a trim.

    ``full`` and ``reduced`` are python-control ``StateSpace`` objects (outputs = states); ``modes`` the
    named modes of ``reduced``, ``full_modes`` those of ``full`` (by correspondence,
    :func:`full_modes_of`); ``method`` "quasi-static" or
    "rotor-states"; ``trim`` the :class:`~sim.trim.VehicleTrim`; ``convergence`` the half-step check
    (``max_relative_change``, ``per_eigenvalue``); ``rotor_jacobian`` (6x15) (quasi-static) and the
    perturbation ``steps`` used.
    """

    full: object
    reduced: object
    modes: list
    full_modes: list
    method: str
    trim: object
    speed_kn: float
    convergence: dict = field(default_factory=dict)
    rotor_jacobian: np.ndarray | None = None
    steps: np.ndarray | None = None

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.reduced.A)

    def mode(self, name: str) -> Mode | None:
        return next((m for m in self.modes if m.name == name), None)

    def as_dict(self) -> dict:
        def sys_dict(sys, modes):
            lam = np.linalg.eigvals(sys.A)
            lam = lam[np.lexsort((lam.imag, lam.real))]
            return {"states": list(sys.state_labels), "inputs": list(sys.input_labels),
                    "A": np.asarray(sys.A).tolist(), "B": np.asarray(sys.B).tolist(),
                    "D": np.asarray(sys.D).tolist(),
                    "eigenvalues": [[float(v.real), float(v.imag)] for v in lam],
                    "modes": [m.as_dict() for m in modes]}

        d = sys_dict(self.reduced, self.modes)
        d.update({"speed_kn": self.speed_kn, "method": self.method,
                  "state_units": list(STATE_UNITS), "input_units": list(INPUT_UNITS),
                  "trim": self.trim.as_user_dict() if hasattr(self.trim, "as_user_dict") else None,
                  "convergence": self.convergence, "reduced": sys_dict(self.reduced, self.modes),
                  "full": sys_dict(self.full, self.full_modes)})
        return d

    def to_json(self, **kw) -> str:
        return json.dumps(self.as_dict(), **kw)

    def save_mat(self, path) -> None:
        """Write A, B, D (reduced and full; outputs = states, D the pitch-rate feedthrough), eigenvalues and
        names to a MATLAB ``.mat`` (atomic)."""
        import io

        from scipy.io import savemat

        from rotor_db.atomic import atomic_write_bytes

        buf = io.BytesIO()
        savemat(buf, {
            "A": np.asarray(self.reduced.A), "B": np.asarray(self.reduced.B),
            "states": np.array(list(self.reduced.state_labels), dtype=object),
            "inputs": np.array(list(self.reduced.input_labels), dtype=object),
            "D": np.asarray(self.reduced.D),
            "A_full": np.asarray(self.full.A), "B_full": np.asarray(self.full.B),
            "D_full": np.asarray(self.full.D),
            "states_full": np.array(list(self.full.state_labels), dtype=object),
            "eigenvalues": np.linalg.eigvals(self.reduced.A),
            "eigenvalues_full": np.linalg.eigvals(self.full.A),
            "mode_names": np.array([m.name for m in self.modes], dtype=object),
            "mode_eigenvalues": np.array([m.eigenvalue for m in self.modes]),
            "speed_kn": float(self.speed_kn),
        })
        from pathlib import Path

        atomic_write_bytes(Path(path), buf.getvalue())


def _ss(A, B, states, D=None):
    import control as ct

    n = len(states)
    D = np.zeros((n, B.shape[1])) if D is None else D
    return ct.ss(A, B, np.eye(n), D, states=list(states), inputs=list(INPUTS), outputs=list(states))


def _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J, rate_filter: float | None = None):
    """Quasi-static model [x9] (module docstring); with ``rate_filter`` (cutoff w [rad/s]) the loop's
    low-pass of the body rates given to the rotor (``sim.loop.RotorRateFilter``, ``y'' + 2 w y' + w^2 y =
    w^2 p_s``) as 6 more states [y_p, y_q, y_r, y_p', y_q', y_r']: the loads see y instead of the
    shaft-axes rates (hub components 3:6)."""
    Lh, Lc = J[:, :12], J[:, 12:]
    if rate_filter is None:
        M = np.eye(9) - FL @ Lh @ Hxd
        A = np.linalg.solve(M, Fx + FL @ Lh @ Hx)
        B = np.linalg.solve(M, np.hstack([FL @ Lc, Ft]))
        return A, B
    w = float(rate_filter)
    Lr = Lh[:, 3:6]
    Ln = Lh.copy()
    Ln[:, 3:6] = 0.0  # the loads' direct dependence on the rates goes through the filter
    M = np.eye(9) - FL @ Ln @ Hxd
    Ax = np.linalg.solve(M, Fx + FL @ Ln @ Hx)
    Ay = np.linalg.solve(M, FL @ Lr)
    Bx = np.linalg.solve(M, np.hstack([FL @ Lc, Ft]))
    # filter input: the shaft-axes rates of the hub motion, Hx x + Hxd x'
    Hr, Hrd = Hx[3:6], Hxd[3:6]
    Rx, Ry, Ru = Hr + Hrd @ Ax, Hrd @ Ay, Hrd @ Bx
    Z3, I3 = np.zeros((3, 3)), np.eye(3)
    A = np.block([[Ax, Ay, np.zeros((9, 3))],
                  [np.zeros((3, 9)), Z3, I3],
                  [w * w * Rx, w * w * (Ry - I3), -2.0 * w * I3]])
    B = np.vstack([Bx, np.zeros((3, Bx.shape[1])), w * w * Ru])
    return A, B


RATE_FILTER_STATES = ("rate_filter_p", "rate_filter_q", "rate_filter_r",
                      "rate_filter_p_dot", "rate_filter_q_dot", "rate_filter_r_dot")
"""Names of the states of the loop's body-rate low-pass (shaft axes) in the quasi-static full model."""


def _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr, Er=None):
    """Full model [x9, z] with the rotor's linear state model (module docstring): (A, B, G), G the
    feedthrough of the change of state that absorbs the loads' pitch-rate terms ``Er`` (6, 3) (zero
    without them)."""
    nz = Ar.shape[0]
    Brh, Brc = Br[:, :12], Br[:, 12:]
    Drh, Drc = Dr[:, :12], Dr[:, 12:]
    M = np.eye(9) - FL @ Drh @ Hxd
    Minv = np.linalg.inv(M)
    # xdot = Ax x + Az z + Bu u
    Ax = Minv @ (Fx + FL @ Drh @ Hx)
    Az = Minv @ (FL @ Cr)
    Bu = Minv @ np.hstack([FL @ Drc, Ft])
    # z' = Ar z + Brh (Hx x + Hxd xdot) + Brc c
    Zx = Brh @ Hx + Brh @ Hxd @ Ax
    Zz = Ar + Brh @ Hxd @ Az
    Zu = np.hstack([Brc, np.zeros((nz, 1))]) + Brh @ Hxd @ Bu
    A = np.block([[Ax, Az], [Zx, Zz]])
    B = np.vstack([Bu, Zu])
    G = np.zeros_like(B)
    if Er is not None:
        # X' = A X + B u + G u' (the loads Er c' drive the airframe, and through the specific force the
        # rotor states): with X~ = X - G u, X~' = A X~ + (B + A G) u and X = X~ + G u
        Gx = Minv @ FL @ np.hstack([Er, np.zeros((6, 1))])
        G = np.vstack([Gx, Brh @ Hxd @ Gx])
        B = B + A @ G
    return A, B, G


def _convergence(Ar1, Ar2, B, B2) -> dict:
    """The half-step check: the eigenvalues of the reduced model with the steps (``Ar1``) and with half
    of them (``Ar2``), matched, and the relative change of the full model's B."""
    l1, l2 = np.linalg.eigvals(Ar1), np.linalg.eigvals(Ar2)
    j = match_eigenvalues(l1, l2)
    scale = np.maximum(np.abs(l1), 0.05)  # near-zero eigenvalues: change relative to 0.05 1/s
    rel = np.abs(l2[j] - l1) / scale
    return {"step_ratio": 0.5, "max_relative_change": float(rel.max()),
            "per_eigenvalue": [{"eigenvalue": [float(a_.real), float(a_.imag)],
                                "half_step": [float(b_.real), float(b_.imag)],
                                "relative_change": float(r_)}
                               for a_, b_, r_ in zip(l1, l2[j], rel, strict=True)],
            "max_relative_change_B": float(np.max(np.abs(B2 - B)) / np.max(np.abs(B)))}


def linearize_at(cfg, rotor, trim, *, ap=None, steps=None, rotor_states: str | bool = "auto",
                 check: bool = True, periodic_tol: float = 1e-8, rotor_jacobian=None) -> LinearModel:
    """Linearize about an existing trim (:class:`~sim.trim.VehicleTrim`); see :func:`linearize_vehicle`.

    ``rotor_jacobian`` (6, 15): reuse a quasi-static rotor-load Jacobian computed before at this trim
    (:attr:`LinearModel.rotor_jacobian`) instead of recomputing it (no convergence check then)."""
    cond = trim.condition
    ap = ap if ap is not None else airframe_params(cfg, altitude0=cond.altitude)
    speed_kn = cond.speed / KT
    has_lin = hasattr(rotor, "linear_model")
    if rotor_states is True and not has_lin:
        raise RotorLinearError(f"the {type(rotor).__name__} main rotor offers no linear state model "
                               "(method linear_model(hub, controls) -> A, B, C, D); use the quasi-static "
                               "model (rotor_states=False)")
    use_states = has_lin if rotor_states == "auto" else bool(rotor_states)
    Fx, FL, Ft, Hx, Hxd = airframe_jacobians(ap, trim)
    st = trim.state
    hub14 = hub_motion_array(ap, st, np.zeros(S.N_STATE))
    hub0 = hub14[:12].copy()
    rho, a = float(hub14[12]), float(hub14[13])
    controls = RotorControls(float(trim.controls[0]), float(trim.controls[1]), float(trim.controls[2]),
                             float(cfg.main_rotor.omega))
    steps = DEFAULT_ROTOR_STEPS.copy() if steps is None else np.asarray(steps, float)
    full_names = list(_X9)
    convergence = {}
    J = None
    if use_states:
        mats = rotor.linear_model(_hub_motion(hub0, rho, a), controls)
        Ar, Br, Cr, Dr = (np.asarray(m, float) for m in mats)
        nz = Ar.shape[0]
        if Br.shape != (nz, 15) or Cr.shape != (6, nz) or Dr.shape != (6, 15):
            raise ValueError(f"{type(rotor).__name__}.linear_model: expected A (nz,nz), B (nz,15), C (6,nz), "
                             f"D (6,15); got {Ar.shape}, {Br.shape}, {Cr.shape}, {Dr.shape}")
        Er = (np.asarray(rotor.control_rate_feedthrough(_hub_motion(hub0, rho, a), controls), float)
              if hasattr(rotor, "control_rate_feedthrough") else None)
        A, B, G = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, Ar, Br, Cr, Dr, Er)
        if check and "step_scale" in inspect.signature(rotor.linear_model).parameters:
            mats2 = rotor.linear_model(_hub_motion(hub0, rho, a), controls, step_scale=0.5)
            A2, B2, _ = _assemble_rotor_states(Fx, FL, Ft, Hx, Hxd, *(np.asarray(m, float) for m in mats2),
                                               Er)
            convergence = _convergence(residualise(A, B, range(8), range(8, A.shape[0]))[0],
                                       residualise(A2, B2, range(8), range(8, A.shape[0]))[0], B, B2)
        znames = list(getattr(rotor, "linear_state_names", None) or [f"rotor_{i}" for i in range(nz)])
        full_names += znames
        method = "rotor-states"
    else:
        G = None
        rs = trim.rotor_state
        if rotor_jacobian is not None:
            J = np.asarray(rotor_jacobian, dtype=float)
            if J.shape != (6, 15):
                raise ValueError(f"rotor_jacobian must have shape (6, 15), got {J.shape}")
            check = False
        else:
            J = rotor_load_jacobian(rotor, hub0, controls, rho, a, steps, rotor_state=rs,
                                    periodic_tol=periodic_tol)
        from sim.loop import ROTOR_RATE_FILTER_RAD_S, uses_rate_filter

        wf = ROTOR_RATE_FILTER_RAD_S if uses_rate_filter(rotor) else None
        A, B = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J, wf)
        if wf is not None:
            full_names += list(RATE_FILTER_STATES)
        method = "quasi-static"
        if check:
            J2 = rotor_load_jacobian(rotor, hub0, controls, rho, a, 0.5 * steps, rotor_state=rs,
                                     periodic_tol=periodic_tol)
            A2, B2 = _assemble_quasi_static(Fx, FL, Ft, Hx, Hxd, J2, wf)
            Ar1, _ = residualise(A, B, range(8), range(8, A.shape[0]))
            Ar2, _ = residualise(A2, B2, range(8), range(8, A.shape[0]))
            convergence = _convergence(Ar1, Ar2, B, B2)
    Ared, Bred = residualise(A, B, range(8), range(8, A.shape[0]))
    full = _ss(A, B, full_names, G)
    reduced = _ss(Ared, Bred, STATES, None if G is None else G[:8])
    modes = modes_of(Ared, STATES, speed_kn)
    return LinearModel(full=full, reduced=reduced, modes=modes,
                       full_modes=full_modes_of(A, full_names, modes), method=method, trim=trim,
                       speed_kn=speed_kn, convergence=convergence, rotor_jacobian=J, steps=steps)


def linearize_vehicle(cfg, rotor, cond, *, x0=None, steps=None, rotor_states: str | bool = "auto",
                      check: bool = True, ap=None) -> LinearModel:
    """Trim the helicopter at ``cond`` (:class:`~sim.trim.FlightCondition`) and linearize about it.

    ``steps`` (15,): rotor-Jacobian half-steps (:data:`DEFAULT_ROTOR_STEPS`); ``rotor_states``: "auto" (use
    the rotor's ``linear_model`` when it has one), True (require it: :class:`RotorLinearError` if absent) or
    False (quasi-static); ``check``: repeat with half the steps and report the eigenvalue change;
    ``x0``: trim warm start. Returns a :class:`LinearModel` (``.full``, ``.reduced``, ``.modes``).
    """
    from sim.trim import trim_vehicle

    if rotor_states is True and not hasattr(rotor, "linear_model"):
        raise RotorLinearError(f"the {type(rotor).__name__} main rotor offers no linear state model "
                               "(method linear_model(hub, controls) -> A, B, C, D); use the quasi-static "
                               "model (rotor_states=False)")
    ap = ap if ap is not None else airframe_params(cfg, altitude0=cond.altitude)
    trim = trim_vehicle(cfg, rotor, cond, ap=ap, x0=x0)
    return linearize_at(cfg, rotor, trim, ap=ap, steps=steps, rotor_states=rotor_states, check=check)


# ----------------------------------------------------------------------------------------------------
# check against the nonlinear model
# ----------------------------------------------------------------------------------------------------
ON_AXIS = {"theta0": ("w",), "theta1s": ("q", "theta"), "theta1c": ("p", "phi"), "theta0_tail": ("r",)}
"""The states a control mainly drives (the on-axis responses of the 2 % check)."""


def _zoh_response(sys_, u, dt: float, n: int) -> np.ndarray:
    """Outputs (n, n_out) of the continuous ``sys_`` (A, B, C, D) at the frame ends of a fixed-step
    flight: row 0 the trim (zero perturbation), row k + 1 after frame k, over which the input ``u[k]``
    (n, n_in) is held (zero-order hold, as the flight loop holds the blade pitches), exact discretisation;
    the feedthrough D acts with the input of the frame just ended."""
    import scipy.linalg as sla

    A, B, C, D = (np.asarray(m, float) for m in (sys_.A, sys_.B, sys_.C, sys_.D))
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = A * dt, B * dt
    E = sla.expm(M)
    Ad, Bd = E[:nx, :nx], E[:nx, nx:]
    x = np.zeros(nx)
    y = np.zeros((n, C.shape[0]))
    for k in range(n - 1):
        x = Ad @ x + Bd @ u[k]
        y[k + 1] = C @ x + D @ u[k]
    return y


@dataclass
class ResponseCheck:
    """Linear against nonlinear response to one control input from trim: ``t`` [s], ``nonlinear`` and
    ``linear`` (n, 8) perturbations of :data:`STATES`, ``errors`` {state: max |lin - nl| / max |nl|}
    over the run, ``peaks`` {state: max |nl|}."""

    control: str
    amplitude: float
    t: np.ndarray
    nonlinear: np.ndarray
    linear: np.ndarray
    errors: dict
    peaks: dict

    def on_axis_error(self) -> float:
        return max(self.errors[s] for s in ON_AXIS[self.control])


def response_check(lm: LinearModel, control: str, amplitude: float, *, duration: float = 2.0,
                   dt: float = 0.005,
                   kind: str = "step", pulse: float = 0.5, rotor=None, cfg_path=None,
                   model: str = "reduced", start: float = 0.05) -> ResponseCheck:
    """Fly the nonlinear vehicle open loop (``sim.loop``, pilot off) from the trim of ``lm`` with a
    ``kind`` ("step" or "doublet" of ``pulse`` [s]) of ``amplitude`` [rad] on the blade pitch ``control``
    at ``start`` [s] (added after the actuators, so not rate limited; after a few frames of trim, so that
    the rotor sees the pitch rate of the step as it would in flight), and the linear model ``lm.reduced``
    (``model = "reduced"``) or ``lm.full`` (``"full"``: with the tail-rotor inflow and the rotor's own
    states, when the rotor offered them) with the same input, held over each frame as the loop holds it (exact
    zero-order-hold discretisation); compare the perturbations of the 8 states over ``start + duration``
    [s]."""
    if model not in ("reduced", "full"):
        raise ValueError(f"response_check: model must be 'reduced' or 'full', got {model!r}")
    from sim.loop import Flight
    from sim.scenario import parse_scenario

    if control not in INPUTS:
        raise ValueError(f"response_check: control {control!r} is not one of {INPUTS}")
    cond = lm.trim.condition
    if not (math.isfinite(start) and 0.0 <= start):
        raise ValueError(f"response_check: start must be >= 0 s, got {start!r}")
    inp = {"channel": control, "kind": kind, "start_s": float(start),
           "amplitude_deg": math.degrees(amplitude)}
    if kind == "doublet":
        inp["pulse_s"] = pulse
    doc = {"name": f"linear-check-{control}", "description": "open-loop input from trim (sim.linearize)",
           "duration_s": float(start + duration), "dt_s": float(dt),
           "initial": {"speed_kn": cond.speed / KT, "altitude_m": cond.altitude,
                       "heading_deg": math.degrees(cond.heading)},
           "inputs": [inp], "pilot": {"enabled": False}}
    if cfg_path is not None:
        doc["aircraft"] = str(cfg_path)
    sc = parse_scenario(doc, "<linear check>")
    fl = Flight(sc, rotor=None if rotor is not None else "full", rotor_model=rotor, trim=lm.trim)
    res = fl.run()
    t = res.channel("t")
    nl = np.column_stack([res.channel(s) for s in STATES])
    nl = nl - nl[0]
    from sim.pilot import precompute_inputs

    plan = precompute_inputs(sc.inputs, t)
    sys_ = lm.reduced if model == "reduced" else lm.full
    lin = _zoh_response(sys_, plan.pitches[:, :4], float(t[1] - t[0]), len(t))[:, : len(STATES)]
    errors, peaks = {}, {}
    for j, s in enumerate(STATES):
        pk = float(np.max(np.abs(nl[:, j])))
        peaks[s] = pk
        errors[s] = float(np.max(np.abs(lin[:, j] - nl[:, j])) / pk) if pk > 0 else 0.0
    return ResponseCheck(control, float(amplitude), t, nl, lin, errors, peaks)

"""NACA 23012 section coefficients over the full +-180 deg angle of attack and Mach 0..1.

The table is built once in Python from the ``[airfoil]`` section of the aircraft configuration
(``load_aircraft().airfoil``) and read in the kernels by :func:`airfoil_coeffs` (bilinear, O(1)).

Coefficients: ``cl`` (perpendicular to the relative wind), ``cd`` (along it), ``cm`` (about the quarter
chord, nose up positive), for the angle of attack ``alpha`` between the chord line (leading-edge
direction) and the direction the wind comes from, in [-pi, pi], and the Mach number of the flow normal
to the span.

Where every number comes from
-----------------------------
From the configuration (``[airfoil]`` keys; the values are NACA 23012 2-D data at Re about 6e6,
Abbott & von Doenhoff, *Theory of Wing Sections*, Dover 1959, App. IV):

- ``lift_slope_per_rad`` (a0 = 6.0 /rad): attached-flow lift slope at low Mach.
- ``zero_lift_angle_deg`` (-1.2 deg): zero-lift angle alpha0.
- ``cl_max`` (1.7) and ``stall_angle_deg`` (16 deg): maximum lift and the angle at which it is reached
  at low Mach.
- ``cd_min`` (0.006): minimum profile drag.
- ``cm_quarter_chord`` (0.0 for the tabbed Bo-105 section): attached-flow moment about c/4.
- ``drag_divergence_mach`` (Mdd = 0.75): onset of the compressibility drag rise and upper bound of the
  Prandtl-Glauert scaling.

From textbooks (formulae, no tuning):

- Prandtl-Glauert: lift slope a(M) = a0 / sqrt(1 - M^2) for M <= Mdd and held at its Mdd value above
  (the linear theory is not valid there; the bound keeps the table finite up to M = 1)
  (Anderson, *Fundamentals of Aerodynamics*, ch. 11; Leishman, *Principles of Helicopter
  Aerodynamics*, 2nd ed., ch. 7).
- Lock's fourth-power drag-rise law: cd_wave = 20 (M - Mcr)^4 for M > Mcr, with
  Mcr = Mdd - (0.1/80)^(1/3) so that d cd/dM = 0.1 at Mdd (the Boeing definition of drag divergence)
  (Lock's empirical law, as used with the Korn equation in Mason's *Configuration Aerodynamics* notes).
- Flat plate in fully separated flow: normal force cn = cd90 sin(alpha), so cl = cn cos(alpha) =
  (cd90/2) sin(2 alpha), cd = cd_min cos^2(alpha) + cd90 sin^2(alpha), with cd90 = 2.0 (Hoerner,
  *Fluid-Dynamic Drag*, 1965: about 2 for a 2-D plate normal to the flow), valid over the whole
  +-180 deg range.
- Pitching moment about the quarter chord from the normal force cn = cl cos(alpha) + cd sin(alpha)
  at the centre of pressure x_cp: cm = -cn (x_cp/c - 0.25); in attached flow x_cp = c/4 (cm = the
  configured cm_quarter_chord), in reversed attached flow x_cp = 3c/4 (the quarter chord seen from the
  leading trailing edge; thin-airfoil theory), in separated flow see below.

Modelling choices (not data; module constants below, change them here):

- Lift round-off before stall: linear up to x1, then a parabola reaching cl_max with zero slope exactly
  at the configured stall angle (C1; x1 = 2 cl_max/a - x_stall follows from those two conditions).
- Negative stall: the cambered section stalls earlier at negative lift; cl_min = -NEG_STALL_RATIO
  cl_max at NEG_STALL_RATIO times the positive stall angle (both measured from alpha0).
- cl_max falls with Mach (measured trend of NACA 0012/23012 sections, Leishman ch. 7): constant up
  to CLMAX_MACH_START = 0.3, linearly down to CLMAX_MACH_FACTOR_DD = 0.55 of its low-speed value at Mdd,
  constant above. The stall angle (from alpha0) scales with cl_max(M)/a(M), so the shape of the lift
  curve is the same at every Mach number.
- Post-stall: the attached branch holds cl_max and blends into the flat plate with a smoothstep over
  STALL_BLEND_DEG = 10 deg beyond the stall angle (C1 everywhere).
- Drag in attached flow: cd_min + DRAG_QUAD alpha^2 with DRAG_QUAD = 0.2 /rad^2 (cd about 0.012 at
  10 deg and 0.021 at 16 deg, the magnitude of the smooth-section polar of Abbott & von Doenhoff);
  drag minimum at alpha = 0 (cl about 0.13, inside the 23012 drag bucket).
- Reversed flow (trailing edge first, |alpha| near 180 deg): an attached branch about alpha = 180 deg
  with REV_SLOPE_RATIO = 0.7 of the lift slope (sharp "leading" edge, early separation), the same
  zero-lift offset (camber keeps its sign under a front-back mirror), cl_max_rev = 0.6 reached at
  REV_STALL_DEG = 10 deg, blend width REV_BLEND_DEG = 10 deg, minimum drag REV_CD_FACTOR = 3 cd_min
  (blunt base facing downstream), same Mach scaling as the forward branch.
- Separated-flow centre of pressure: moves linearly with |alpha| from X_CP_STALL = 0.325 c at
  alpha = 0 to mid-chord at 90 deg and to 0.675 c at 180 deg (symmetric about 90 deg; mid-chord at
  90 deg is the flat-plate value). With the blend weights this gives the "moment stall" (cm about
  -0.1 at 25-30 deg) and -cd90/4 = -0.5 at 90 deg.
- The three regimes are blended with the weights w_f (forward attached), w_r (reversed attached) and
  1 - w_f - w_r (flat plate), for cl, cd and cm alike.
- Compressibility acts on the slopes and stall (Prandtl-Glauert, cl_max(M)) and on the drag (wave drag
  added at every angle of attack); the flat-plate coefficients themselves do not depend on Mach.

The result is C1 in alpha (every seam of the piecewise formulae is slope-matched, and the blend weights
are flat where |alpha| enters), periodic at +-180 deg, and continuous (piecewise smooth) in Mach.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rotor_db.jit import njit

__all__ = [
    "AirfoilTable",
    "build_naca23012_table",
    "airfoil_coeffs",
    "naca23012_coeffs",
    "CD90",
]

# --- textbook constants -------------------------------------------------------------------------------
CD90 = 2.0
"""Drag of a 2-D flat plate normal to the flow (Hoerner, Fluid-Dynamic Drag, ch. 3)."""
LOCK_COEFF = 20.0
"""Lock's fourth-power drag-rise law cd_wave = 20 (M - Mcr)^4."""

# --- modelling choices (see the module docstring) ----------------------------------------------------
NEG_STALL_RATIO = 0.8
CLMAX_MACH_START = 0.3
CLMAX_MACH_FACTOR_DD = 0.55
STALL_BLEND_DEG = 10.0
DRAG_QUAD = 0.2
REV_SLOPE_RATIO = 0.7
REV_CL_MAX = 0.6
REV_STALL_DEG = 10.0
REV_BLEND_DEG = 10.0
REV_CD_FACTOR = 3.0
X_CP_STALL = 0.325

_DEG = math.pi / 180.0


class AirfoilTable(NamedTuple):
    """Uniform-grid section coefficient tables (kernel input).

    ``cl``, ``cd``, ``cm`` have shape (n_mach, n_alpha); row i is Mach ``mach_min + i*dmach``, column j
    is alpha ``alpha_min + j*dalpha`` [rad] with ``alpha_min = -pi`` and the last column at +pi
    (identical to the first: the table is periodic).
    """

    alpha_min: float
    dalpha: float
    mach_min: float
    dmach: float
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray


def _wrap(x):
    """Wrap angles into [-pi, pi)."""
    return x - 2.0 * np.pi * np.floor((x + np.pi) / (2.0 * np.pi))


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _rounded_lift(x, a, xs_pos, clmax_pos, xs_neg, clmax_neg):
    """Attached-flow lift vs x = alpha - alpha0: linear slope ``a``, parabolic round-off to ``clmax_pos``
    at ``xs_pos`` (and to ``-clmax_neg`` at ``-xs_neg``) with zero slope there, constant beyond (C1)."""
    cl = a * x
    for sign, xs, clm in ((1.0, xs_pos, clmax_pos), (-1.0, xs_neg, clmax_neg)):
        x1 = 2.0 * clm / a - xs
        xx = sign * x
        quad = clm - a * (xs - xx) ** 2 / (2.0 * (xs - x1))
        val = np.where(xx >= xs, clm, np.where(xx > x1, quad, a * xx))
        cl = np.where(xx > 0.0, sign * val, cl)
    return cl


def _attached_weight(x, xs_pos, xs_neg, width):
    """1 inside [-xs_neg, xs_pos], smoothstep down to 0 over ``width`` beyond either stall angle."""
    return (1.0 - _smoothstep((x - xs_pos) / width)) * (1.0 - _smoothstep((-x - xs_neg) / width))


def _check_params(af):
    a0, clm = af.lift_slope, af.cl_max
    xs = af.stall_angle - af.zero_lift_angle
    if not (clm / a0 < xs < 2.0 * clm / a0):
        raise ValueError(
            "airfoil: inconsistent [airfoil] values: stall_angle_deg - zero_lift_angle_deg = "
            f"{math.degrees(xs):.3f} deg must lie between cl_max/lift_slope_per_rad = "
            f"{math.degrees(clm / a0):.3f} deg and twice that (the lift curve must reach cl_max = {clm} at "
            "the stall angle with a round-off no longer than its linear part)"
        )
    xs_rev = REV_STALL_DEG * _DEG
    a_rev = REV_SLOPE_RATIO * a0
    if not (REV_CL_MAX / a_rev < xs_rev < 2.0 * REV_CL_MAX / a_rev):
        raise ValueError(
            "airfoil: reversed-flow constants REV_CL_MAX, REV_STALL_DEG, REV_SLOPE_RATIO inconsistent"
        )


def naca23012_coeffs(airfoil_cfg, alpha, mach):
    """Evaluate the NACA 23012 model (module docstring) at arrays ``alpha`` [rad] and ``mach`` (broadcast).

    This is the analytic definition that :func:`build_naca23012_table` samples; use the table in kernels.
    Returns ``(cl, cd, cm)`` arrays.
    """
    af = airfoil_cfg
    _check_params(af)
    alpha = np.asarray(alpha, dtype=np.float64)
    mach = np.asarray(mach, dtype=np.float64)
    alpha, mach = np.broadcast_arrays(alpha, mach)
    a_w = _wrap(alpha)

    # compressibility: Prandtl-Glauert slope bounded at Mdd, cl_max(M) trend, Lock drag rise
    mdd = af.drag_divergence_mach
    m_pg = np.clip(mach, 0.0, mdd)
    beta = np.sqrt(1.0 - m_pg * m_pg)
    f_clmax = 1.0 - (1.0 - CLMAX_MACH_FACTOR_DD) * np.clip(
        (mach - CLMAX_MACH_START) / (mdd - CLMAX_MACH_START), 0.0, 1.0
    )
    shape = beta * f_clmax  # stall angles scale with cl_max(M)/a(M)
    m_cr = mdd - (0.1 / (4.0 * LOCK_COEFF)) ** (1.0 / 3.0)
    cd_wave = LOCK_COEFF * np.clip(mach - m_cr, 0.0, None) ** 4

    # forward attached branch (x from the zero-lift angle)
    a_fwd = af.lift_slope / beta
    xs_pos = (af.stall_angle - af.zero_lift_angle) * shape
    xs_neg = NEG_STALL_RATIO * (af.stall_angle - af.zero_lift_angle) * shape
    x_f = _wrap(a_w - af.zero_lift_angle)
    cl_f = _rounded_lift(
        x_f, a_fwd, xs_pos, af.cl_max * f_clmax, xs_neg, NEG_STALL_RATIO * af.cl_max * f_clmax
    )
    cd_f = af.cd_min + DRAG_QUAD * a_w * a_w
    w_f = _attached_weight(x_f, xs_pos, xs_neg, STALL_BLEND_DEG * _DEG)

    # reversed-flow attached branch about alpha = 180 deg
    delta = _wrap(a_w - np.pi)
    x_r = _wrap(delta - af.zero_lift_angle)
    a_rev = REV_SLOPE_RATIO * a_fwd
    xs_rev = REV_STALL_DEG * _DEG * shape
    clmax_rev = REV_CL_MAX * f_clmax
    cl_r = _rounded_lift(x_r, a_rev, xs_rev, clmax_rev, xs_rev, clmax_rev)
    cd_r = REV_CD_FACTOR * af.cd_min + DRAG_QUAD * delta * delta
    w_r = _attached_weight(x_r, xs_rev, xs_rev, REV_BLEND_DEG * _DEG)

    # flat plate (Hoerner) over the whole range
    s, c = np.sin(a_w), np.cos(a_w)
    cl_p = CD90 * s * c
    cd_p = af.cd_min * c * c + CD90 * s * s

    w_p = 1.0 - w_f - w_r
    cl = w_f * cl_f + w_r * cl_r + w_p * cl_p
    cd = w_f * cd_f + w_r * cd_r + w_p * cd_p + cd_wave
    # moment about c/4 from the normal force at the centre of pressure (module docstring)
    cn = cl * c + cd * s
    x_cp_sep = 0.5 - (0.5 - X_CP_STALL) * (1.0 - 2.0 * np.abs(a_w) / np.pi)
    cm = w_f * af.cm_quarter_chord + w_r * (-cn * 0.5) + w_p * (-cn * (x_cp_sep - 0.25))
    return cl, cd, cm


def build_naca23012_table(
    airfoil_cfg, dalpha_deg: float = 0.5, dmach: float = 0.05, mach_max: float = 1.0
) -> AirfoilTable:
    """Sample the NACA 23012 model (module docstring) on a uniform grid over [-180, 180] deg x [0, mach_max].

    ``airfoil_cfg`` is ``load_aircraft().airfoil`` (SI, radians). ``dalpha_deg`` must divide 360.
    """
    n_half = 180.0 / dalpha_deg
    if dalpha_deg <= 0.0 or abs(n_half - round(n_half)) > 1e-9:
        raise ValueError(f"build_naca23012_table: dalpha_deg = {dalpha_deg} must be positive and divide 180")
    n_m = mach_max / dmach
    if dmach <= 0.0 or abs(n_m - round(n_m)) > 1e-9:
        raise ValueError(
            f"build_naca23012_table: dmach = {dmach} must be > 0 and divide mach_max = {mach_max}"
        )
    n_alpha = 2 * int(round(n_half)) + 1
    n_mach = int(round(n_m)) + 1
    alpha = np.linspace(-np.pi, np.pi, n_alpha)
    mach = np.linspace(0.0, mach_max, n_mach)
    cl, cd, cm = naca23012_coeffs(airfoil_cfg, alpha[None, :], mach[:, None])
    cl, cd, cm = (np.ascontiguousarray(v, dtype=np.float64) for v in (cl, cd, cm))
    for v in (cl, cd, cm):  # exact periodicity (the two end columns are the same angle)
        v[:, -1] = v[:, 0]
    return AirfoilTable(-np.pi, 2.0 * np.pi / (n_alpha - 1), 0.0, mach_max / (n_mach - 1), cl, cd, cm)


@njit
def airfoil_coeffs(tab, alpha, mach):
    """Section (cl, cd, cm) at angle of attack ``alpha`` [rad, any real: wrapped into [-pi, pi)] and
    ``mach`` (clamped to the table), by bilinear interpolation in ``tab`` (:class:`AirfoilTable`).

    O(1), no allocation. Non-finite input gives NaN coefficients (the caller checks its outputs).
    """
    if not (math.isfinite(alpha) and math.isfinite(mach)):
        return math.nan, math.nan, math.nan
    n_mach, n_alpha = tab.cl.shape
    a = alpha - 2.0 * math.pi * math.floor((alpha + math.pi) / (2.0 * math.pi))
    xa = (a - tab.alpha_min) / tab.dalpha
    i = int(math.floor(xa))
    if i < 0:
        i = 0
    elif i > n_alpha - 2:
        i = n_alpha - 2
    ta = xa - i
    xm = (mach - tab.mach_min) / tab.dmach
    if xm < 0.0:
        xm = 0.0
    elif xm > n_mach - 1:
        xm = float(n_mach - 1)
    j = int(math.floor(xm))
    if j > n_mach - 2:
        j = n_mach - 2
    tm = xm - j
    w00 = (1.0 - tm) * (1.0 - ta)
    w01 = (1.0 - tm) * ta
    w10 = tm * (1.0 - ta)
    w11 = tm * ta
    cl = w00 * tab.cl[j, i] + w01 * tab.cl[j, i + 1] + w10 * tab.cl[j + 1, i] + w11 * tab.cl[j + 1, i + 1]
    cd = w00 * tab.cd[j, i] + w01 * tab.cd[j, i + 1] + w10 * tab.cd[j + 1, i] + w11 * tab.cd[j + 1, i + 1]
    cm = w00 * tab.cm[j, i] + w01 * tab.cm[j, i + 1] + w10 * tab.cm[j + 1, i] + w11 * tab.cm[j + 1, i + 1]
    return cl, cd, cm

"""Helicopter shapes for the Rerun 3-D view, and the tip-path-plane attitude of the main-rotor disc.

Everything here is in body axes (x forward, y right, z down, origin at the CG) or shaft axes
(``sim.conventions.body_to_shaft_dcm``), in metres and radians. The shapes are for display only: the
fuselage is an ellipsoid plus boxes sized from the aircraft file where it has a number (rotor radii, hub,
tail-rotor, tailplane and fin positions, fuselage reference length), and from proportions of the
reference length elsewhere.

Quaternions handed to Rerun are ``xyzw`` (Rerun's order); the frame record stores them scalar first.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

__all__ = [
    "HeliGeometry",
    "RotorDisc",
    "rotor_disc_quat_xyzw",
    "bo105_geometry",
    "geometry_from_aircraft",
    "quat_mul_xyzw",
    "rotor_quat_xyzw",
    "shaft_to_body_quat_xyzw",
    "tpp_normal_shaft",
    "tpp_quat_xyzw",
]


class RotorDisc(NamedTuple):
    """One main rotor of an aircraft with several: its entity name, hub position from the CG (body axes
    [m]), radius [m] and body-to-shaft matrix."""

    name: str
    hub: tuple[float, float, float]
    radius: float
    body_to_shaft: tuple


class HeliGeometry(NamedTuple):
    """Display geometry of a helicopter (body axes, m; angles rad): the single main rotor's fields, and for
    an aircraft with several main rotors ``discs`` (one :class:`RotorDisc` each; the first is also
    ``rotor_radius`` and ``hub``). A part the aircraft does not have has zero size."""

    rotor_radius: float  # main rotor R [m]
    hub: tuple[float, float, float]  # hub position from the CG, body axes [m]
    shaft_tilt_forward: float  # [rad]
    tail_rotor_radius: float  # [m]
    tail_rotor: tuple[float, float, float]  # tail-rotor hub from the CG, body axes [m]
    fuselage_length: float  # overall fuselage length [m]
    tailplane_x: float  # [m]
    tailplane_span: float  # [m]
    fin: tuple[float, float, float]  # fin centre from the CG [m]
    fin_height: float  # [m]
    discs: tuple = ()  # RotorDisc of every main rotor (aircraft with [[main_rotors]])


def rotor_disc_quat_xyzw(body_to_shaft) -> np.ndarray:
    """Rotation (xyzw) of a rotor's shaft axes into body axes (the disc in its shaft x-y plane)."""
    from sim.conventions import dcm_to_quat

    q = dcm_to_quat(np.asarray(body_to_shaft, float).T)  # v_body = S^T v_shaft (scalar first)
    return np.array([q[1], q[2], q[3], q[0]])


def geometry_from_aircraft(cfg) -> HeliGeometry:
    """Display geometry from an ``AircraftConfig`` (``sim.config.aircraft.load_aircraft``): one disc per
    main rotor for the ``[[main_rotors]]`` layout (no hub position in ``[vehicle]``)."""
    if cfg.vehicle.hub_above_cg is None:
        discs = tuple(RotorDisc("".join(c if c.isalnum() else "_" for c in e.name.lower()),
                                tuple(float(a) for a in e.position), float(e.main_rotor.radius),
                                tuple(map(tuple, np.asarray(e.body_to_shaft, float))))
                      for e in cfg.rotors)
        tr, tp, fin = cfg.tail_rotor, cfg.tailplane, cfg.fin
        return HeliGeometry(
            rotor_radius=discs[0].radius, hub=discs[0].hub, shaft_tilt_forward=0.0,
            tail_rotor_radius=tr.radius if tr is not None else 0.0,
            tail_rotor=(tr.x, 0.0, tr.z) if tr is not None else (0.0, 0.0, 0.0),
            fuselage_length=cfg.fuselage.reference_length,
            tailplane_x=tp.x if tp is not None else 0.0,
            tailplane_span=math.sqrt(5.0 * tp.area) if tp is not None else 0.0,
            fin=(fin.x, 0.0, fin.z) if fin is not None else (0.0, 0.0, 0.0),
            fin_height=math.sqrt(1.8 * fin.area) if fin is not None else 0.0,
            discs=discs)
    v, mr, tr = cfg.vehicle, cfg.main_rotor, cfg.tail_rotor
    # hub: cg_ahead_of_hub > 0 puts the hub behind the CG; hub_above_cg > 0 is up (negative z)
    hub = (-v.cg_ahead_of_hub, 0.0, -v.hub_above_cg)
    # visual only: the Bo-105 tail rotor sits on the port side of the fin
    tail = (tr.x, -0.3, tr.z)
    # aspect ratio about 5 for the tailplane and about 1.8 (height/chord) for the fin
    tp_span = math.sqrt(5.0 * cfg.tailplane.area)
    fin_h = math.sqrt(1.8 * cfg.fin.area)
    return HeliGeometry(
        rotor_radius=mr.radius,
        hub=hub,
        shaft_tilt_forward=v.shaft_tilt_forward,
        tail_rotor_radius=tr.radius,
        tail_rotor=tail,
        fuselage_length=cfg.fuselage.reference_length,
        tailplane_x=cfg.tailplane.x,
        tailplane_span=tp_span,
        fin=(cfg.fin.x, 0.0, cfg.fin.z),
        fin_height=fin_h,
    )


def bo105_geometry() -> HeliGeometry:
    """Display geometry of the default aircraft file (Bo-105)."""
    from sim.config.aircraft import load_aircraft

    return geometry_from_aircraft(load_aircraft())


def quat_mul_xyzw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of xyzw quaternions, broadcast over leading axes (shape (..., 4))."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ],
        axis=-1,
    )


def shaft_to_body_quat_xyzw(shaft_tilt_forward: float) -> np.ndarray:
    """Rotation taking shaft-axes vectors to body axes (the transpose of ``body_to_shaft_dcm``).

    A rotation about body y by ``-shaft_tilt_forward``: shaft z points down and aft.
    """
    h = -0.5 * shaft_tilt_forward
    return np.array([0.0, math.sin(h), 0.0, math.cos(h)])


def tpp_normal_shaft(beta1c, beta1s) -> np.ndarray:
    """Upward unit normal of the tip-path plane in shaft axes (z down), shape (..., 3).

    Flapping beta(psi) = beta0 + beta1c cos(psi) + beta1s sin(psi) [rad], psi from the tail in the
    direction of rotation, blade span e_r = (-cos psi, sin psi, 0) (``sim.conventions``). The tip height
    above the hub plane is R beta, so the plane is h = R (-beta1c x + beta1s y): beta1c > 0 tilts the
    disc forward, beta1s > 0 tilts it to the left (port). Exact plane through the tips for the
    first-harmonic tip path: normal proportional to (tan beta1c, -tan beta1s, -1).
    """
    b1c = np.asarray(beta1c, float)
    b1s = np.asarray(beta1s, float)
    n = np.stack([np.tan(b1c), -np.tan(b1s), -np.ones_like(b1c)], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)


def tpp_quat_xyzw(beta1c, beta1s) -> np.ndarray:
    """Rotation (xyzw) taking the untilted disc (normal -z_shaft) to the tip-path plane, shape (..., 4).

    The shortest rotation from (0, 0, -1) to :func:`tpp_normal_shaft`; axis (n_y, -n_x, 0) / |.|.
    """
    n = tpp_normal_shaft(beta1c, beta1s)
    # rotation from e = (0,0,-1) to n: q = (e x n, 1 + e.n) normalised (half-angle form, no acos)
    ex = n[..., 1]  # (e x n)_x = e_y n_z - e_z n_y = n_y
    ey = -n[..., 0]  # (e x n)_y = e_z n_x - e_x n_z = -n_x
    w = 1.0 - n[..., 2]  # 1 + e.n = 1 - n_z
    q = np.stack([ex, ey, np.zeros_like(ex), w], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rotor_quat_xyzw(beta1c: np.ndarray, beta1s: np.ndarray, shaft_tilt_forward: float) -> np.ndarray:
    """Tip-path-plane axes -> body axes rotation (xyzw), shape (n, 4), for 1-D flapping arrays.

    Equal to ``quat_mul_xyzw(shaft_to_body_quat_xyzw(tilt), tpp_quat_xyzw(beta1c, beta1s))`` written
    out (the shaft rotation is about y only and the TPP rotation has no z part): cheaper for the few
    rows of one telemetry batch.
    """
    tx, ty = np.tan(beta1c), -np.tan(beta1s)  # normal ~ (tx, ty, -1)
    inv = 1.0 / np.sqrt(tx * tx + ty * ty + 1.0)
    nx, ny, nz = tx * inv, ty * inv, -inv
    bx, by, bw = ny, -nx, 1.0 - nz
    inv_q = 1.0 / np.sqrt(bx * bx + by * by + bw * bw)
    bx, by, bw = bx * inv_q, by * inv_q, bw * inv_q
    h = -0.5 * shaft_tilt_forward
    sy, cy = math.sin(h), math.cos(h)
    out = np.empty((len(bx), 4))
    out[:, 0] = cy * bx
    out[:, 1] = cy * by + sy * bw
    out[:, 2] = -sy * bx
    out[:, 3] = cy * bw - sy * by
    return out


def disc_ring(radius: float, n: int = 48) -> np.ndarray:
    """Closed circle of ``n`` + 1 points in the plane z = 0 (shape (n + 1, 3))."""
    a = np.linspace(0.0, 2.0 * math.pi, n + 1)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)], axis=-1)


def log_static_shapes(rec, world: str, geo: HeliGeometry, color=(200, 200, 210)) -> None:
    """Log the static airframe shapes under ``{world}/heli`` (body axes) on recording stream ``rec``.

    Logs: ``heli/fuselage`` (cabin ellipsoid), ``heli/tail`` (boom, tailplane, fin boxes),
    ``heli/main_rotor/disc`` and ``heli/main_rotor/ring`` (in tip-path-plane axes, shaft z down),
    ``heli/tail_rotor`` (disc in the body x-z plane), ``heli/axes`` (body axes arrows is done by the
    caller with ``TransformAxes3D``).
    """
    import rerun as rr

    L = geo.fuselage_length
    hub = geo.hub
    rr_col = [*color, 255]
    if geo.discs:  # several main rotors: a body between them, every disc at its hub in its shaft axes
        span = max(abs(d.hub[1]) for d in geo.discs)
        rec.log(
            f"{world}/heli/fuselage",
            rr.Ellipsoids3D(centers=[(0.0, 0.0, 0.3 * hub[2])],
                            half_sizes=[(0.3 * L, 0.25 * L, 0.15 * L)], colors=[rr_col], fill_mode="solid"),
            static=True,
        )
        rec.log(  # the arms to the hubs
            f"{world}/heli/tail",
            rr.Boxes3D(centers=[(0.0, 0.0, hub[2])], half_sizes=[(0.03, span, 0.02)], colors=[rr_col],
                       fill_mode="solid"),
            static=True,
        )
        for d in geo.discs:
            path = f"{world}/heli/rotors/{d.name}"
            rec.log(path, rr.Transform3D(translation=d.hub,
                                         quaternion=rr.Quaternion(xyzw=rotor_disc_quat_xyzw(d.body_to_shaft))),
                    static=True)
            rec.log(f"{path}/disc", rr.Ellipsoids3D(half_sizes=[(d.radius, d.radius, 0.01 * d.radius)],
                                                    colors=[[90, 140, 255, 70]], fill_mode="solid"),
                    static=True)
            rec.log(f"{path}/ring", rr.LineStrips3D([disc_ring(d.radius)], colors=[[60, 100, 255, 255]],
                                                    radii=[0.006 * d.radius]), static=True)
        return
    cabin_half = (0.27 * L, 0.095 * L, 0.1 * L)
    cabin_c = (0.04 * L, 0.0, hub[2] + 1.2 * cabin_half[2] + 0.15)
    rec.log(
        f"{world}/heli/fuselage",
        rr.Ellipsoids3D(centers=[cabin_c], half_sizes=[cabin_half], colors=[rr_col], fill_mode="solid"),
        static=True,
    )
    tail_x0 = cabin_c[0] - 0.6 * cabin_half[0]
    tail_x1 = geo.tail_rotor[0]
    # the boom runs from the back of the cabin into the lower part of the fin (tailplane on the boom)
    boom_z = geo.fin[2] + 0.35 * geo.fin_height
    boom_c = (0.5 * (tail_x0 + tail_x1), 0.0, boom_z)
    boom_h = (0.5 * abs(tail_x0 - tail_x1), 0.12, 0.15)
    tp_c = (geo.tailplane_x, 0.0, boom_z)
    tp_h = (0.2, 0.5 * geo.tailplane_span, 0.02)
    fin_c = geo.fin
    fin_h = (0.3, 0.03, 0.5 * geo.fin_height)
    rec.log(
        f"{world}/heli/tail",
        rr.Boxes3D(
            centers=[boom_c, tp_c, fin_c],
            half_sizes=[boom_h, tp_h, fin_h],
            colors=[rr_col, rr_col, rr_col],
            fill_mode="solid",
        ),
        static=True,
    )
    R = geo.rotor_radius
    rec.log(
        f"{world}/heli/main_rotor/disc",
        rr.Ellipsoids3D(half_sizes=[(R, R, 0.02)], colors=[[90, 140, 255, 70]], fill_mode="solid"),
        static=True,
    )
    rec.log(
        f"{world}/heli/main_rotor/ring",
        rr.LineStrips3D([disc_ring(R)], colors=[[60, 100, 255, 255]], radii=[0.03]),
        static=True,
    )
    r = geo.tail_rotor_radius
    rec.log(
        f"{world}/heli/tail_rotor",
        rr.Ellipsoids3D(
            centers=[geo.tail_rotor],
            half_sizes=[(r, 0.02, r)],
            colors=[[255, 160, 60, 110]],
            fill_mode="solid",
        ),
        static=True,
    )

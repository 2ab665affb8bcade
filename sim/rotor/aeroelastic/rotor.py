"""The full nonlinear aeroelastic rotor behind the rotor contract (:mod:`sim.rotor.contract`).

:class:`AeroelasticRotor` owns the state of every blade (coupled modal amplitudes and rates), the
Pitt–Peters inflow states and the azimuth, and advances them with the compiled kernel
:func:`sim.rotor.aeroelastic.dynamics.advance` (one call per batch of fixed azimuth steps).

Python-side checks: controls must be finite and inside the configuration's control ranges, the hub
motion finite with positive density and speed of sound (``ValueError`` naming the quantity); a run
whose modal amplitudes or inflow leave their admissible range raises :class:`RotorDivergence` naming
the time, the blade and the quantity, with the partial time history attached (``.result``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from sim.config.aircraft import load_aircraft
from sim.io.frame import Channel
from sim.rotor.aeroelastic import dynamics as dyn
from sim.rotor.aeroelastic.params import ModelOptions, RotorModel, build_model
from sim.rotor.contract import HUB_LOAD_NAMES, HubMotion, RotorControls

__all__ = ["AeroelasticRotor", "RunResult", "RotorDivergence", "input_row"]


class RunResult(NamedTuple):
    """Time history of a run; row k is the state after step k (SI, shaft axes for hub loads).

    ``t`` [s], ``psi`` [rad] azimuth of blade 1 (unwrapped), ``hub`` (n, 6) hub loads on the airframe
    (X, Y, Z [N], L, M, N [N m]), ``hub_aero`` (n, 6) their aerodynamic part, ``root`` (n, nb, 6) root
    loads of each blade on the hub in its blade frame (radial, lead, up; moments about those axes),
    ``tip`` (n, nb, 3) tip flap w [m], lag v [m], elastic twist [rad], ``lam`` (n, 3) inflow states,
    ``y`` (n, ny) full states or None, ``inputs`` (n, 18) the input rows at those times, ``dt`` [s].
    """

    t: np.ndarray
    psi: np.ndarray
    hub: np.ndarray
    hub_aero: np.ndarray
    root: np.ndarray
    tip: np.ndarray
    lam: np.ndarray
    y: np.ndarray | None
    inputs: np.ndarray
    dt: float

    @property
    def thrust(self) -> np.ndarray:
        return -self.hub[:, 2]

    @property
    def power(self) -> np.ndarray:
        return self.hub[:, 5] * self.inputs[:, dyn.IN_OMEGA]

    def __len__(self) -> int:
        return self.t.shape[0]


class RotorDivergence(RuntimeError):
    """A run left the admissible range; ``result`` holds the time history computed up to there."""

    def __init__(self, message: str, result: RunResult, time: float, blade: int | None, quantity: str):
        super().__init__(message)
        self.result = result
        self.time = time
        self.blade = blade
        self.quantity = quantity


_CONTROL_NAMES = ("theta0 (collective)", "theta1s (longitudinal cyclic)", "theta1c (lateral cyclic)")


def input_row(hub: HubMotion, controls: RotorControls) -> np.ndarray:
    """The kernel input row (see ``dynamics.py``) of a hub motion and controls (no range checks)."""
    row = np.empty(dyn.N_INPUT)
    row[dyn.IN_VEL : dyn.IN_VEL + 3] = hub.vel
    row[dyn.IN_OMEGA_HUB : dyn.IN_OMEGA_HUB + 3] = hub.omega_b
    row[dyn.IN_ACC : dyn.IN_ACC + 3] = hub.acc
    row[dyn.IN_ALPHA_HUB : dyn.IN_ALPHA_HUB + 3] = hub.alpha
    row[dyn.IN_RHO] = hub.rho
    row[dyn.IN_A] = hub.a
    row[dyn.IN_THETA0] = controls.theta0
    row[dyn.IN_THETA1S] = controls.theta1s
    row[dyn.IN_THETA1C] = controls.theta1c
    row[dyn.IN_OMEGA] = controls.omega
    return row


class AeroelasticRotor:
    """Elastic-blade rotor, every blade time-marched on its own (see ``dynamics.py`` for the model).

    Parameters
    ----------
    config : ``AircraftConfig`` (default: the shipped Bo-105) or a path to an aircraft TOML.
    options : :class:`~sim.rotor.aeroelastic.params.ModelOptions` (modes, stations, azimuth step); keyword
        arguments override single fields, e.g. ``AeroelasticRotor(dpsi_deg=2.5)``.
    """

    def __init__(self, config=None, options: ModelOptions | None = None, **kw):
        if config is None or isinstance(config, (str, bytes)) or hasattr(config, "__fspath__"):
            config = load_aircraft(config)
        opt = (options or ModelOptions())._replace(**kw) if kw else (options or ModelOptions())
        self.config = config
        self.model: RotorModel = build_model(config, opt)
        P = self.model.params
        self.nb = P.nb
        self.n_modes = P.n
        self.n_inflow = int(P.n_inflow)
        self.n_states = 2 * P.nb * P.n + P.n_inflow + P.n_ua
        self.dpsi = math.radians(opt.dpsi_deg)
        self.steps_per_rev = int(round(360.0 / opt.dpsi_deg))
        self._hist = np.zeros((self.steps_per_rev + 1, P.nb * P.n))
        self._hist_info = np.zeros(2, dtype=np.int64)
        self.y = np.zeros(self.n_states)
        self.clock = np.zeros(2)
        self._loads = np.zeros(6)
        self._omega = self.model.omega
        self._step_buffers = {}
        self.reset()

    # ------------------------------------------------------------------ state
    @property
    def params(self):
        return self.model.params

    @property
    def modes(self):
        return self.model.modes

    def reset(self, trim_state=None) -> None:
        """Reset to rest (undeformed blades, momentum-theory inflow guess, psi = 0, t = 0) or to
        ``trim_state`` = a state vector (n_states,) or a dict with ``y`` and optionally ``psi``, ``t``."""
        self.clock[:] = 0.0
        self._hist_info[:] = 0
        self._loads[:] = 0.0
        if trim_state is None:
            self.y[:] = 0.0
            # momentum-theory guess of the mean inflow (Peters-He: lambda0 = phi_1^0 alpha_1^0)
            self.y[2 * self.nb * self.n_modes] = 0.05 / float(self.model.params.ph_eq_scale[0])
            if self.model.params.n_ua:  # unsteady aerodynamics: fast lags start in equilibrium (tau < 0)
                self.y[-1] = -1.0
            return
        if isinstance(trim_state, dict):
            y = np.asarray(trim_state["y"], dtype=float)
            self.clock[0] = float(trim_state.get("t", 0.0))
            self.clock[1] = float(trim_state.get("psi", 0.0))
        else:
            y = np.asarray(trim_state, dtype=float)
        if y.shape != (self.n_states,) or not np.all(np.isfinite(y)):
            raise ValueError(f"reset: trim state must be {self.n_states} finite values, got shape {y.shape}")
        self.y[:] = y

    def get_state(self) -> dict:
        """A copy of the full state (for warm starts): ``{"y", "psi", "t"}``."""
        return {"y": self.y.copy(), "psi": float(self.clock[1]), "t": float(self.clock[0])}

    def set_state(self, state: dict) -> None:
        self.y[:] = state["y"]
        self.clock[1] = state["psi"]
        self.clock[0] = state["t"]
        self._hist_info[:] = 0

    # ------------------------------------------------------------------ checks
    def check_controls(self, controls: RotorControls) -> None:
        """``ValueError`` if a control is not finite or outside the configuration's range."""
        vals = (controls.theta0, controls.theta1s, controls.theta1c)
        for name, v, (lo, hi) in zip(_CONTROL_NAMES, vals, self.model.control_range, strict=False):
            if not math.isfinite(v):
                raise ValueError(f"control {name} = {v} is not finite")
            if not (lo - 1e-9 <= v <= hi + 1e-9):
                raise ValueError(
                    f"control {name} = {math.degrees(v):.3f} deg is outside the range "
                    f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg of {self.config.path} "
                    f"(main_rotor.control_range)"
                )
        om = controls.omega
        if not (math.isfinite(om) and 0.2 * self.model.omega <= om <= 1.5 * self.model.omega):
            raise ValueError(
                f"control omega = {om} rad/s must be finite and within 20%..150% of the design rotor speed "
                f"{self.model.omega:g} rad/s"
            )

    @staticmethod
    def check_hub(hub: HubMotion) -> None:
        for name in ("vel", "omega_b", "acc", "alpha"):
            v = np.asarray(getattr(hub, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise ValueError(f"hub motion {name} must be 3 finite values, got {getattr(hub, name)!r}")
        for name in ("rho", "a"):
            v = getattr(hub, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"hub motion {name} must be finite and positive, got {v!r}")

    def check_rows(self, rows: np.ndarray) -> None:
        """Checks of a whole input schedule (rows of ``input_row``)."""
        rows = np.asarray(rows)
        bad = ~np.isfinite(rows)
        if bad.any():
            k, c = np.argwhere(bad)[0]
            raise ValueError(f"input row {k}, column {c}: value {rows[k, c]} is not finite")
        for col, name, (lo, hi) in zip(
            (dyn.IN_THETA0, dyn.IN_THETA1S, dyn.IN_THETA1C),
            _CONTROL_NAMES,
            self.model.control_range,
            strict=False,
        ):
            v = rows[:, col]
            if v.min() < lo - 1e-9 or v.max() > hi + 1e-9:
                k = int(np.argmax((v < lo - 1e-9) | (v > hi + 1e-9)))
                raise ValueError(
                    f"control {name} = {math.degrees(v[k]):.3f} deg at input row {k} is outside the range "
                    f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg of {self.config.path}"
                )
        if rows[:, dyn.IN_RHO].min() <= 0 or rows[:, dyn.IN_A].min() <= 0:
            raise ValueError("hub motion rho and a must be positive")
        om = rows[:, dyn.IN_OMEGA]
        if om.min() < 0.2 * self.model.omega or om.max() > 1.5 * self.model.omega:
            raise ValueError(f"rotor speed must be within 20%..150% of {self.model.omega:g} rad/s")

    # ------------------------------------------------------------------ marching
    def run_rows(
        self,
        rows: np.ndarray,
        n_steps: int,
        dt: float,
        store_states: bool = False,
        settle: float = 0.0,
        check: bool = True,
    ) -> RunResult:
        """March ``n_steps`` steps of ``dt`` [s] with input rows (1, 18) (constant) or
        (n_steps + 1, 18) (at the step boundaries). Raises :class:`RotorDivergence` (partial result
        attached)."""
        rows = np.ascontiguousarray(np.atleast_2d(rows), dtype=np.float64)
        if check:
            self.check_rows(rows)
        if rows.shape[0] not in (1, n_steps + 1):
            raise ValueError(f"input rows: need 1 or n_steps + 1 = {n_steps + 1} rows, got {rows.shape[0]}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"time step dt must be positive, got {dt!r}")
        P = self.model.params
        nb, ny = self.nb, self.n_states
        N = int(n_steps)
        out_t = np.full(N, np.nan)
        out_psi = np.full(N, np.nan)
        out_hub = np.full((N, 6), np.nan)
        out_hub_a = np.full((N, 6), np.nan)
        out_root = np.full((N, nb, 6), np.nan)
        out_tip = np.full((N, nb, 3), np.nan)
        out_lam = np.full((N, 3), np.nan)
        out_y = np.full((N if store_states else 0, ny), np.nan)
        status = np.zeros(4, dtype=np.int64)
        if settle > 0.0:
            n_rev = 2.0 * math.pi / (rows[0, dyn.IN_OMEGA] * dt)
            if abs(n_rev - self.steps_per_rev) > 1e-6 or rows.shape[0] != 1:
                raise ValueError("settling force needs constant inputs and the model's azimuth step")
        k = dyn.advance(
            P,
            self.model.table,
            self.y,
            self.clock,
            rows,
            N,
            float(dt),
            float(settle),
            self._hist,
            self._hist_info,
            out_t,
            out_psi,
            out_hub,
            out_hub_a,
            out_root,
            out_tip,
            out_lam,
            out_y,
            status,
        )
        if rows.shape[0] == 1:
            inputs = np.repeat(rows, N, axis=0)
        else:
            inputs = rows[1:]
        res = RunResult(
            out_t[:k],
            out_psi[:k],
            out_hub[:k],
            out_hub_a[:k],
            out_root[:k],
            out_tip[:k],
            out_lam[:k],
            out_y[:k] if store_states else None,
            inputs[:k],
            float(dt),
        )
        if status[0] != dyn.STATUS_OK:
            raise self._divergence(status, res)
        if k > 0:
            self._loads[:] = out_hub[k - 1]
            self._omega = float(inputs[k - 1, dyn.IN_OMEGA])
        return res

    def _divergence(self, status, res: RunResult) -> RotorDivergence:
        step, blade, idx = int(status[1]), int(status[2]), int(status[3])
        t = float(res.t[-1]) if len(res) else float(self.clock[0])
        if blade < 0:
            name = self.inflow_state_names[idx]
            what = f"inflow state {name}"
            val = self.y[2 * self.nb * self.n_modes + idx]
            detail = f"|{name}| = {abs(val):.4g} > 2"
            bl = None
        else:
            m = self.model.modes
            what = f"blade {blade + 1} {m.kinds[idx]} mode {m.kind_index[idx]}"
            q = self.y[blade * self.n_modes + idx]
            qd = self.y[self.nb * self.n_modes + blade * self.n_modes + idx]
            detail = (
                f"|q| = {abs(q):.4g} (limit {self.model.params.q_limit[idx]:.4g}), |q_dot| = {abs(qd):.4g}"
            )
            bl = blade + 1
        msg = (
            f"t = {t:.4f} s (step {step + 1}): {what} diverged ({detail}); "
            f"{len(res)} steps computed are kept in .result"
        )
        return RotorDivergence(msg, res, t, bl, what)

    def march(
        self,
        hub: HubMotion,
        controls: RotorControls,
        n_steps: int,
        store_states: bool = False,
        settle: float = 0.0,
    ) -> RunResult:
        """March ``n_steps`` azimuth steps at constant hub motion and controls."""
        self.check_hub(hub)
        self.check_controls(controls)
        dt = self.dpsi / controls.omega
        return self.run_rows(
            input_row(hub, controls)[None, :], n_steps, dt, store_states, settle, check=False
        )

    # ------------------------------------------------------------------ contract
    def step(self, hub: HubMotion, controls: RotorControls, dt: float) -> np.ndarray:
        """Advance ``dt`` [s] with sub-steps no larger than the model's azimuth step; returns the hub
        loads (6,) on the airframe at the end (shaft axes)."""
        self.check_hub(hub)
        self.check_controls(controls)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"step: dt must be positive, got {dt!r} s")
        n_sub = max(1, int(math.ceil(controls.omega * dt / self.dpsi - 1e-9)))
        buf = self._step_buffers.get(n_sub)
        if buf is None:  # reused output buffers: no Python-side allocation per frame beyond the row
            nb, ny = self.nb, self.n_states
            buf = (
                np.empty(n_sub), np.empty(n_sub), np.empty((n_sub, 6)), np.empty((n_sub, 6)),
                np.empty((n_sub, nb, 6)), np.empty((n_sub, nb, 3)), np.empty((n_sub, 3)),
                np.empty((0, ny)), np.zeros(4, dtype=np.int64),
            )
            self._step_buffers[n_sub] = buf
        row = input_row(hub, controls)[None, :]
        k = dyn.advance(self.model.params, self.model.table, self.y, self.clock, row, n_sub, dt / n_sub, 0.0,
                        self._hist, self._hist_info, *buf)
        if buf[-1][0] != dyn.STATUS_OK:
            res = RunResult(buf[0][:k].copy(), buf[1][:k].copy(), buf[2][:k].copy(), buf[3][:k].copy(),
                            buf[4][:k].copy(), buf[5][:k].copy(), buf[6][:k].copy(), None,
                            np.repeat(row, k, axis=0), dt / n_sub)
            raise self._divergence(buf[-1], res)
        self._loads[:] = buf[2][n_sub - 1]
        self._omega = float(controls.omega)
        return self._loads.copy()

    @property
    def loads(self) -> np.ndarray:
        return self._loads.copy()

    @property
    def torque(self) -> float:
        return float(self._loads[5])

    @property
    def power(self) -> float:
        return float(self._loads[5] * self._omega)

    def periodic_mean(self, hub: HubMotion, controls: RotorControls, tol: float = 2e-5,
                      per_tol: float | None = None) -> np.ndarray:
        """Mean hub loads (6,) over one revolution of the periodic steady state at (hub, controls); the
        rotor is left in that periodic state (a warm start for the next call). ``tol``, ``per_tol``: see
        :func:`~sim.rotor.aeroelastic.trim.periodic_state`."""
        from sim.rotor.aeroelastic.trim import periodic_state

        return periodic_state(self, hub, controls, tol=tol, per_tol=per_tol).mean.copy()

    @property
    def state_channels(self) -> tuple:
        ch = [
            Channel("rotor_psi", "rad", "azimuth of blade 1"),
            Channel("lambda0", "-", "Pitt-Peters mean inflow (down, / Omega R)"),
            Channel("lambda_s", "-", "Pitt-Peters lateral inflow harmonic"),
            Channel("lambda_c", "-", "Pitt-Peters longitudinal inflow harmonic"),
        ]
        m = self.model.modes
        for b in range(self.nb):
            for kind, idx in zip(m.kinds, m.kind_index, strict=False):
                ch.append(
                    Channel(
                        f"blade{b + 1}_{kind}{idx}",
                        "-",
                        f"blade {b + 1} modal amplitude (unit modal mass, kg^0.5 m) of {kind} mode {idx}",
                    )
                )
        return tuple(ch)

    @property
    def inflow_state_names(self) -> tuple:
        """Names of the inflow states in ``y`` (Pitt-Peters or Peters-He, ``peters_he.py``)."""
        if self.model.options.inflow == "peters-he":
            from sim.rotor.aeroelastic.peters_he import layout

            o = self.model.options
            return layout(o.ph_max_harmonic, o.ph_max_power).state_names()
        return ("lambda0", "lambda_s", "lambda_c")

    def inflow_equivalent(self) -> np.ndarray:
        """(lambda0, lambda_s, lambda_c) of the current inflow state: the Pitt-Peters states, or the
        uniform and linear components of the lowest Peters-He shapes."""
        P = self.model.params
        il = 2 * self.nb * self.n_modes
        if self.model.options.inflow == "peters-he":
            return P.ph_eq_scale * self.y[il + P.ph_eq_index]
        return self.y[il : il + 3].copy()

    def state_values(self) -> np.ndarray:
        return np.concatenate(
            ([self.clock[1] % (2 * math.pi)], self.inflow_equivalent(), self.y[: self.nb * self.n_modes])
        )

    @property
    def hub_load_names(self):
        return HUB_LOAD_NAMES

"""The isolated full rotor's free response at one flight condition: does a disturbance die out?

    python -m tools.free_response --mu 0 --mu-z -0.03 [--aircraft bo105] [--no-wake-curvature]
                                  [--revs 150] [--pulse-deg 0.2] [--json]

trims the isolated aeroelastic rotor at the hub-wind condition (mu, mu_z) as a database build job does
(``tools.buildjob.hub_at``: velocity (mu, 0, -mu_z) Omega R, 1 g along the shaft; thrust the aircraft's
weight, zero hub moments, the collective range widened by 4 deg), gives it a one-revolution pulse of
longitudinal cyclic and marches it ``--revs`` revolutions at the trim controls. It prints the hub
moments' departure from the trimmed revolution per block of 10 revolutions, and the growth rate sigma
[1/s] of the slowest motion: the least-squares slope of the log of the per-revolution peak departure
over the second half of the run (negative: it dies out; positive: the trim is unstable and a harmonic
response there is not a linear one), with the frequency [rad/s] of that motion from the spectrum of the
roll moment over the second half (fixed frame: a cyclic blade mode at nu/rev shows at (1 +- nu) Omega).
The departure is taken from a second march from the same trim state without the pulse, so the trim's own
residual drift does not count. ``--no-wake-curvature`` runs the same without the
wake-curvature inflow.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

__all__ = ["free_response", "main"]


def free_response(aircraft=None, mu: float = 0.0, mu_z: float = 0.0, wake_curvature: bool = True,
                  revs: int = 150, pulse_deg: float = 0.2) -> dict:
    """Trim, pulse and march the isolated rotor (module docstring). Returns a dict with ``sigma_1_s``,
    ``omega_rad_s``, ``peaks`` (per 10 revolutions: max |dL|, |dM| [N m], max |dZ| [N]), ``theta0_deg``."""
    from sim.conventions import G0
    from sim.rotor.aeroelastic import dynamics as dyn
    from sim.rotor.aeroelastic.rotor import input_row
    from sim.rotor.aeroelastic.trim import trim_rotor
    from tools.buildjob import _rotor, hub_at, trim_guess

    if revs < 20:
        raise ValueError(f"revs {revs!r}: at least 20 revolutions (the growth rate is fitted on the "
                         "last half)")
    # the build job's rotor, its collective range widened as the database trim widens it
    rotor = _rotor(aircraft, {} if wake_curvature else {"wake_curvature": False}, math.radians(4.0))
    m = rotor.model
    hub = hub_at(mu, mu_z, m.omega * m.radius, 1.225, 340.294)
    thrust = rotor.config.vehicle.mass * G0
    tr = trim_rotor(rotor, hub, thrust, (0.0, 0.0), controls0=trim_guess(rotor, mu, mu_z, thrust, hub.rho))
    n = rotor.steps_per_rev
    dt = rotor.dpsi / m.omega
    rows = np.repeat(input_row(hub, tr.controls)[None, :], revs * n + 1, axis=0)
    rotor.set_state(tr.state)
    still = rotor.run_rows(rows, revs * n, dt).hub  # the trim's own small drift, without the pulse
    rows[:n, dyn.IN_THETA1S] += math.radians(pulse_deg)
    rotor.set_state(tr.state)
    y = rotor.run_rows(rows, revs * n, dt).hub - still
    per_rev = np.abs(y[:, 3:5]).reshape(revs, n, 2).max(axis=(1, 2))
    # the slowest motion: the second half, down to where the departure reaches rounding
    half = np.arange(revs // 2, revs)
    half = half[per_rev[half] > 1e-9 * per_rev.max()]
    t_rev = 2.0 * math.pi / m.omega
    if half.size < 5:
        raise ValueError(f"the departure died out to rounding before revolution {revs // 2 + 5}; "
                         f"give fewer revs than {revs}")
    sigma = float(np.polyfit(half * t_rev, np.log(per_rev[half]), 1)[0])
    tail = y[(revs // 2) * n:, 3]
    spec = np.abs(np.fft.rfft(tail - tail.mean()))
    freqs = 2.0 * math.pi * np.fft.rfftfreq(tail.size, dt)
    omega_peak = float(freqs[1:][np.argmax(spec[1:])])  # the pulse-free march took the periodic part out
    peaks = [[float(v) for v in (*np.abs(y[b * n:(b + 10) * n, 3:5]).max(axis=0),
                                 np.abs(y[b * n:(b + 10) * n, 2]).max())] for b in range(0, revs, 10)]
    return {"mu": mu, "mu_z": mu_z, "wake_curvature": wake_curvature, "revs": revs,
            "theta0_deg": math.degrees(tr.controls.theta0), "sigma_1_s": sigma, "omega_rad_s": omega_peak,
            "peaks": peaks}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m tools.free_response", description=__doc__.splitlines()[0])
    p.add_argument("--aircraft", default=None, help="aircraft name or TOML (default bo105)")
    p.add_argument("--mu", type=float, required=True, help="in-plane advance ratio")
    p.add_argument("--mu-z", type=float, required=True,
                   help="axial velocity ratio, positive down through the disc")
    p.add_argument("--no-wake-curvature", action="store_true", help="without the wake-curvature inflow")
    p.add_argument("--revs", type=int, default=150,
                   help="revolutions marched after the pulse (default 150)")
    p.add_argument("--pulse-deg", type=float, default=0.2,
                   help="longitudinal cyclic pulse [deg] (default 0.2)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    a = p.parse_args(argv)
    try:
        r = free_response(a.aircraft, a.mu, a.mu_z, not a.no_wake_curvature, a.revs, a.pulse_deg)
    except (OSError, ValueError, RuntimeError) as e:
        print(f"free_response: {e}", file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(r, indent=1))
        return 0
    print(f"mu {r['mu']:.3f}, mu_z {r['mu_z']:.3f}, wake curvature {'on' if r['wake_curvature'] else 'off'}, "
          f"trim theta0 {r['theta0_deg']:.2f} deg")
    for b, (dl, dm, dz) in enumerate(r["peaks"]):
        print(f"revs {10 * b:4d}-{10 * b + 10:<4d} max |dL| {dl:9.1f} N m  |dM| {dm:9.1f} N m  "
              f"|dZ| {dz:8.1f} N")
    word = "grows" if r["sigma_1_s"] > 0 else "decays"
    print(f"sigma {r['sigma_1_s']:+.3f} 1/s ({word}) at {r['omega_rad_s']:.2f} rad/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

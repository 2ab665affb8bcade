"""The blade's rotating natural frequencies as a JSON-able summary (what ``helisim modes`` prints): the
coupled modes of the rotating-beam finite elements (:func:`sim.rotor.aeroelastic.modes.blade_modes`) at
the configuration's rotor speed, in per rev, Hz and rad/s."""

from __future__ import annotations

import math

__all__ = ["modes_summary"]


def modes_summary(cfg, theta0: float = 0.0, n_elements: int = 20, n_flap: int = 3, n_lag: int = 2,
                  n_torsion: int = 1) -> dict:
    """The modes of the blade of ``cfg`` (an ``AircraftConfig``) at root pitch ``theta0`` [rad]."""
    from sim.rotor.aeroelastic.modes import blade_modes

    m = blade_modes(cfg, theta=theta0, n_elements=n_elements, n_flap=n_flap, n_lag=n_lag, n_torsion=n_torsion)
    return {
        "aircraft": cfg.name,
        "theta0_deg": math.degrees(theta0),
        "n_elements": n_elements,
        "omega_rad_s": m.omega_ref,
        "modes": [
            {"kind": k, "index": i, "freq_per_rev": float(f / m.omega_ref),
             "freq_hz": float(f / (2 * math.pi)), "freq_rad_s": float(f)}
            for k, i, f in zip(m.kinds, m.kind_index, m.freqs, strict=True)
        ],
    }

"""Power budget of a trimmed helicopter: where the engine power goes.

Parts (all [W], they add up to ``total`` exactly):

- ``main_rotor_induced``, ``main_rotor_profile``: the main rotor's induced and profile power from its
  blade-element energy balance (:mod:`sim.rotor.aeroelastic.power`; a rotor without ``power_split``, e.g.
  the ROM, gives ``None`` for both and its shaft power minus the propulsive power as
  ``main_rotor_induced_and_profile``);
- ``parasite_fuselage``, ``parasite_hub``, ``parasite_empennage`` (tailplane and fin), ``parasite_tail_rotor``
  (the tail rotor's drag force): the drag power ``-F . v_air`` of each airframe part (``v_air`` the
  velocity of the part relative to the air);
- ``climb_and_other``: the main rotor's propulsive power minus the parasite powers: the climb power
  ``W V_climb`` in a climb, the work of the airframe forces in a turn or sideslip, zero in steady level
  flight;
- ``tail_rotor``: the tail rotor's shaft power;
- ``transmission_and_accessories``: the drive-train losses ``(P_main + P_tail)(1/eta - 1)`` plus the
  accessory power (``[vehicle]`` transmission_efficiency, accessory_power_W);
- ``total``: the engine power, ``(P_main + P_tail) / eta + P_accessories``: what a flight test measures.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PARTS", "power_breakdown", "engine_power"]

PARTS = ("main_rotor_induced", "main_rotor_profile", "parasite_fuselage", "parasite_hub",
         "parasite_empennage", "parasite_tail_rotor", "climb_and_other", "tail_rotor",
         "transmission_and_accessories")


def engine_power(cfg, shaft_power: float) -> float:
    """Engine power [W] for the main plus tail rotor shaft power ``shaft_power`` [W]."""
    v = cfg.vehicle
    return shaft_power / v.transmission_efficiency + v.accessory_power


def power_breakdown(cfg, rotor, hub, controls, diag, main_power: float, hub_drag_loads=None) -> dict:
    """The power budget (module docstring) of a converged trim.

    ``rotor``, ``hub``, ``controls``: the main rotor in its trimmed periodic state, its hub motion and
    controls; ``diag``: the airframe diagnostics of the trim (``sim.core.airframe.DIAG_NAMES``);
    ``main_power``: the main rotor's shaft power of the trim [W]; ``hub_drag_loads`` (6,) body axes at O:
    the hub-and-mast drag contained in the fuselage part, if any.
    """
    from sim.core.airframe import D_FIN, D_FUS, D_TP, D_TR, D_TR_POWER, D_VAIR

    v_air = np.asarray(diag[D_VAIR:D_VAIR + 3], dtype=float)

    def drag_power(off):
        return float(-np.dot(diag[off:off + 3], v_air))

    p_hub = 0.0 if hub_drag_loads is None else float(-np.dot(np.asarray(hub_drag_loads)[:3], v_air))
    parasite = {"parasite_fuselage": drag_power(D_FUS) - p_hub, "parasite_hub": p_hub,
                "parasite_empennage": drag_power(D_TP) + drag_power(D_FIN),
                "parasite_tail_rotor": drag_power(D_TR)}
    p_tail = float(diag[D_TR_POWER])
    out = {}
    p_main = float(main_power)
    if hasattr(rotor, "power_split"):
        sp = rotor.power_split(hub, controls)
        p_prop = sp.propulsive
        out["main_rotor_induced"] = sp.induced
        out["main_rotor_profile"] = p_main - sp.induced - sp.propulsive
    else:
        # without an energy split: the propulsive power is taken as the parasite powers (level flight)
        p_prop = sum(parasite.values())
        out["main_rotor_induced"] = out["main_rotor_profile"] = None
        out["main_rotor_induced_and_profile"] = p_main - p_prop
    out.update(parasite)
    out["climb_and_other"] = p_prop - sum(parasite.values())
    out["tail_rotor"] = p_tail
    shaft = p_main + p_tail
    total = engine_power(cfg, shaft)
    out["transmission_and_accessories"] = total - shaft
    out["main_rotor_shaft"] = p_main
    out["total"] = total
    return out

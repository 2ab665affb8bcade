"""The main-rotor models behind one contract (:mod:`sim.rotor.contract`): the reduced-order model read
from a rotor database (:mod:`sim.rotor.rom`) and the full nonlinear aeroelastic model
(:mod:`sim.rotor.aeroelastic`)."""

ROTOR_MODELS = ("full", "rom")
"""The main-rotor model names: ``full`` (aeroelastic) and ``rom`` (the shipped rotor database)."""

DEFAULT_ROTOR = "rom"
"""The main-rotor model used when none is chosen: by :class:`sim.loop.Flight` and :func:`sim.loop.fly`,
every ``helisim`` command with a ``--rotor`` option and a scenario without a ``rotor`` key."""

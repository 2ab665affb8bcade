"""The ``helisim`` verbs: each module parses its arguments and prints; the work is in the library."""

from sim.rotor import DEFAULT_ROTOR, ROTOR_MODELS


def add_rotor_argument(parser, help: str = "main-rotor model", default: str | None = DEFAULT_ROTOR) -> None:
    """The ``--rotor`` option: one of :data:`sim.rotor.ROTOR_MODELS`, by default
    :data:`sim.rotor.DEFAULT_ROTOR` (``default=None``: decided later, e.g. by the scenario)."""
    shown = f"; default: {default}" if default is not None else ""
    parser.add_argument("--rotor", choices=ROTOR_MODELS, default=default, help=help + shown)

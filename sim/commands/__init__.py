"""The ``helisim`` verbs: each module parses its arguments and prints; the work is in the library."""


def add_aircraft_argument(parser, help: str = "aircraft") -> None:
    """The ``--aircraft NAME|FILE.toml`` option (``--config`` is its older name): a shipped aircraft
    (``bo105``, ``side_by_side``) or an aircraft TOML; default the Bo-105. Stored as ``args.config``."""
    from sim.config.aircraft import shipped_aircraft

    names = ", ".join(shipped_aircraft())
    parser.add_argument("--aircraft", "--config", dest="config", default=None, metavar="NAME|FILE.toml",
                        help=f"{help}: a shipped one ({names}) or an aircraft TOML (default: bo105)")

"""What several commands share: ``--rotor`` (the main-rotor model), ``--json`` (print the result as JSON)
and ``--out FILE.json`` (save it)."""

from __future__ import annotations

import json
from pathlib import Path

from sim.rotor import DEFAULT_ROTOR, ROTOR_MODELS


def add_rotor_argument(parser, help: str = "main-rotor model", default: str | None = DEFAULT_ROTOR) -> None:
    """The ``--rotor`` option: one of :data:`sim.rotor.ROTOR_MODELS`, by default
    :data:`sim.rotor.DEFAULT_ROTOR` (``default=None``: decided later, e.g. by the scenario)."""
    shown = f"; default: {default}" if default is not None else ""
    parser.add_argument("--rotor", choices=ROTOR_MODELS, default=default, help=help + shown)


def rotor_of(args, cfg):
    """The main rotor of ``--rotor`` for aircraft ``cfg`` (``sim.loop.make_rotor``); a model that cannot
    be loaded here is a ``ValueError`` naming the option."""
    from sim.loop import make_rotor

    try:
        return make_rotor(args.rotor, cfg)
    except ImportError as e:
        raise ValueError(f"--rotor {args.rotor}: the rotor model is not available ({e})") from None


def add_json_arguments(p, what: str = "the result") -> None:
    """``--json`` and ``--out FILE.json`` on parser ``p``."""
    p.add_argument("--json", action="store_true", help=f"print {what} as JSON")
    p.add_argument("--out", default=None, metavar="FILE.json",
                   help=f"also save {what} as JSON (what `helisim report` renders, e.g. under docs/results/)")


def check_out(args) -> None:
    """Refuse an ``--out`` that is not a ``.json`` file before any work is done."""
    out = getattr(args, "out", None)
    if out is not None and not str(out).lower().endswith(".json"):
        raise ValueError(f"--out {out!r}: the result is saved as JSON (FILE.json)")
    if out is not None and not Path(out).resolve().parent.is_dir():
        raise ValueError(f"--out {out!r}: directory {Path(out).resolve().parent} does not exist")


def emit_json(args, doc, indent: int = 2) -> None:
    """Save ``doc`` to ``--out`` (atomically; sorted keys, so the same result gives the same bytes) and
    print it with ``--json``."""
    text = json.dumps(doc, indent=indent, sort_keys=True) + "\n"
    if getattr(args, "out", None):
        from rotor_db.atomic import atomic_write_bytes

        atomic_write_bytes(Path(args.out), text.encode())
    if args.json:
        print(text, end="")

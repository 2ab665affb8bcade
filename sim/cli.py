"""``helisim``: the command line. Each verb lives in its own module, imported only when it runs.

A verb module exposes ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code). Errors that
users can fix (bad config, bad scenario, impossible trim) are raised as :class:`UserError` subclasses or
``ValueError`` with a message naming what and where; the CLI prints them without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import signal
import sys

from sim.stopping import exit_code

# verb -> (module, one-line help). The CLI is the outermost shell: it may dispatch to `tools`.
VERBS: dict[str, tuple[str, str]] = {
    "modes": ("sim.commands.modes", "rotating natural frequencies of the blade (fan plot with --plot)"),
    "rotor-trim": ("sim.commands.rotor_trim", "trim the isolated main rotor at a flight condition"),
    "rotor-run": ("sim.commands.rotor_run", "run the isolated rotor with prescribed hub motion and controls"),
    "trim": ("sim.commands.trim", "trim the whole helicopter at a speed and climb rate"),
    "fly": ("sim.commands.fly", "fly a scenario (headless, or real time with --realtime)"),
    "trim-sweep": ("sim.commands.trim_sweep", "trim curves against speed"),
    "linearize": ("sim.commands.linearize", "linear model, modes and participation about trim"),
    "db": ("sim.commands.db", "rotor database files: `helisim db inspect FILE`"),
    "build-db": ("tools.build_db", "build the rotor database from the full aeroelastic model"),
    "validate-db": ("tools.validate_db", "validate a rotor database against the full model"),
    "batch": ("tools.batch", "fly a campaign of scenario variants on Dask (resumable; runs.parquet)"),
    "compare": ("sim.commands.compare", "overlay flown runs (of campaigns or fly) in one Rerun recording"),
    "bench": ("tools.bench", "benchmarks of the real-time budget (JSON)"),
    "vibration": ("tools.vibration_sweep", "N_b/rev vibratory hub loads of the full rotor against speed"),
    "design-study": ("tools.design_study", "response-surface blade design study for low vibration"),
    "report": ("tools.report", "the validation report (docs/validation.md, figures, README headline table) "
                               "rendered from the committed results"),
}


def _available_verbs() -> dict[str, tuple[str, str]]:
    out = {}
    for verb, (mod, help_) in VERBS.items():
        if importlib.util.find_spec(mod) is not None:
            out[verb] = (mod, help_)
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="helisim", description="Real-time helicopter flight simulator")
    from sim import __version__

    parser.add_argument("--version", action="version", version=f"helisim {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    sub.required = True
    for verb, (mod, help_) in _available_verbs().items():
        p = sub.add_parser(verb, help=help_, description=help_)
        p.set_defaults(_module=mod)
        # argument definitions are cheap; import lazily only the selected verb's module below
        p.set_defaults(_verb=verb)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    # two passes: find the verb, then let its module add its arguments
    verbs = _available_verbs()
    verb = next((a for a in argv if not a.startswith("-")), None)
    if verb in verbs:
        module = importlib.import_module(verbs[verb][0])
        sub_parser = parser._subparsers._group_actions[0].choices[verb]  # noqa: SLF001
        module.add_arguments(sub_parser)
    args = parser.parse_args(argv)
    module = importlib.import_module(args._module)
    from sim.stopping import Interrupted, interrupt_on_signals

    try:
        # SIGINT / SIGTERM end a verb where it is, with what it finished kept (the flight loop and the
        # job runners install their own handlers to stop at a step boundary)
        with interrupt_on_signals():
            return int(module.run(args) or 0)
    except (ValueError, FileNotFoundError) as e:  # user-fixable: clear message, no traceback
        print(f"helisim {args._verb}: error: {e}", file=sys.stderr)
        return 2
    except (Interrupted, KeyboardInterrupt) as e:
        signum = getattr(e, "signum", signal.SIGINT)
        print(f"helisim {args._verb}: {Interrupted(signum)}: what finished is kept (results cached as they "
              f"finish, files written whole); the same command resumes from there", file=sys.stderr)
        return exit_code(signum)


if __name__ == "__main__":
    sys.exit(main())

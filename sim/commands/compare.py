"""``helisim compare RUN_DIR... --rerun FILE.rrd|spawn``: overlay flown runs in one Rerun recording.

Each ``RUN_DIR`` is the output directory of a ``helisim fly`` (``runs/<scenario>/``), a run of a campaign
(``<campaign dir>/runs/<id>/``) or a whole campaign directory (all its runs, or those of ``--runs``). Every
run gets its own entity root (``/<name>``: the directory's name, made unique with its parent's) and the
recording's blueprint puts the same channel of every run on one plot and all the aircraft in one 3-D view
(``sim.io.telemetry.compare_recording``). E.g. the same scenario flown with ``--rotor rom`` and
``--rotor full`` into two directories, or the heaviest and lightest runs of a weight campaign.
"""

from __future__ import annotations

import re
from pathlib import Path


def add_arguments(p) -> None:
    p.add_argument("runs", nargs="+", metavar="RUN_DIR",
                   help="run directories (helisim fly --out, or a campaign's runs/<id>), or campaign "
                        "directories")
    p.add_argument("--rerun", required=True, metavar="TARGET",
                   help="FILE.rrd to write, or spawn[=PORT] / connect[=URL] / serve[=HOST:PORT] (a live "
                        "viewer)")
    p.add_argument("--runs", dest="select", metavar="ID,ID...",
                   help="with a campaign directory: only these run ids (default every run)")
    p.add_argument("--names", metavar="NAME,NAME...", help="entity root of each run, in order (default: "
                                                           "the directory names)")
    p.add_argument("--decimation", type=int, default=4, metavar="N", help="log every N-th recorded row "
                                                                           "(default 4)")


def _history(d: Path) -> Path:
    for fmt in ("npz", "parquet", "csv"):
        p = d / f"history.{fmt}"
        if p.is_file():
            return p
    raise FileNotFoundError(f"{d}: no history.npz, history.parquet or history.csv (not a run directory; "
                            "a run directory is what helisim fly --out or helisim batch writes per run)")


def run_dirs(paths, select=None) -> list[Path]:
    """The run directories of ``paths`` (a campaign directory expands to its runs, or to ``select``)."""
    out = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise FileNotFoundError(f"{p}: no such directory")
        if (p / "runs").is_dir() and (p / "campaign.json").is_file():
            ids = sorted(d.name for d in (p / "runs").iterdir() if d.is_dir())
            if select:
                missing = [s for s in select if s not in ids]
                if missing:
                    raise ValueError(f"{p}: --runs {missing[0]!r}: no such run (runs: {', '.join(ids[:6])}"
                                     f"{' ...' if len(ids) > 6 else ''})")
                ids = list(select)
            out += [p / "runs" / i for i in ids if any((p / "runs" / i).glob("history.*"))]
        else:
            out.append(p)
    if not out:
        raise ValueError("compare: no run with a recorded history among " + ", ".join(map(str, paths)))
    return out


def _clean(s: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]", "_", s) or "run"


def run_names(dirs, names=None) -> list[str]:
    """Entity roots: ``names`` (checked), or the directory names, made unique with the parent's."""
    if names is not None:
        if len(names) != len(dirs):
            raise ValueError(f"--names: {len(names)} names for {len(dirs)} runs")
        bad = [n for n in names if _clean(n) != n]
        if bad:
            raise ValueError(f"--names: {bad[0]!r}: only letters, digits, '_' and '-' (it becomes /{bad[0]})")
        if len(set(names)) != len(names):
            raise ValueError("--names: the names must differ")
        return list(names)
    base = [_clean(d.name) for d in dirs]
    out = []
    for d, b in zip(dirs, base, strict=True):
        n = b if base.count(b) == 1 else _clean(f"{d.parent.name}_{d.name}")
        if d.parent.name == "runs" and base.count(b) > 1:  # a campaign run: its campaign directory's name
            n = _clean(f"{d.parent.parent.name}_{d.name}")
        k, m = 2, n
        while m in out:
            m, k = f"{n}_{k}", k + 1
        out.append(m)
    return out


def run(args) -> int:
    from sim.io.frame import Channel, FrameSchema
    from sim.io.record import read_record
    from sim.io.telemetry import compare_recording

    if args.decimation < 1:
        raise ValueError(f"--decimation {args.decimation}: must be >= 1")
    select = [s for s in args.select.split(",") if s] if args.select else None
    dirs = run_dirs(args.runs, select)
    names = run_names(dirs, [n for n in args.names.split(",")] if args.names else None)
    runs = {}
    for d, n in zip(dirs, names, strict=True):
        rec = read_record(_history(d))
        desc = rec.descriptions or ("",) * len(rec.names)
        schema = FrameSchema(tuple(Channel(a, u, s)
                                   for a, u, s in zip(rec.names, rec.units, desc, strict=True)))
        runs[n] = (schema, rec.data)
    roots = compare_recording(args.rerun, runs, decimation=args.decimation)
    for d, r in zip(dirs, roots, strict=True):
        print(f"{r}: {d}")
    print(f"{len(roots)} runs in {args.rerun}")
    return 0

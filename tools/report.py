"""``helisim report [--out docs/validation.md] [--check]``: the validation and benchmark report, rendered
from committed machine-readable results only.

It writes ``docs/validation.md`` (tables), its figures ``docs/figures/*.png`` and the headline table of
``README.md`` (between ``<!-- BEGIN helisim report: headline -->`` and ``<!-- END helisim report:
headline -->``) from the result JSON files in the repository: the rotor database's validation and build
reports (``rotor_db/data/``), the benchmark result (``docs/bench_results.json``) and the results saved by
the commands under ``docs/results/`` (``helisim trim ... --json --out docs/results/trim_hover.json`` and
the like), all paths relative to the checkout it runs in (``--root``, default the current directory). It
runs no model. A figure or a number changes in the docs by rerunning the command that
wrote its JSON and then ``helisim report``, never by hand.

Deterministic: the same inputs give the same bytes of markdown (the input files in their order, fixed
number formats, no dates, no versions); figures are drawn with matplotlib's default style and written
without the matplotlib version or a date.

``--check`` renders everything in memory and compares it with what is committed: the markdown and the
README block byte for byte, and each figure by the digest recorded in its PNG (a ``tEXt`` chunk
``helisim-report-digest``: SHA-256 of the data the figure plots and of the source code of its drawing
functions). Figures are not compared by pixels, which depend on the matplotlib and freetype build of the
machine; for the same reason ``helisim report`` rewrites a figure only when its digest changed. It exits 1
with one line per difference, naming the file (and the figure or the first differing line).

Sections
--------
The report is a registry of sections (:func:`section`), each a small function from one or more result
files to markdown and figures. The sections live in the modules of ``tools/report_sections/`` (every
module there is imported; one topic per module, so that sections are added without touching anyone
else's). To add one:

1. make the command that measures it write JSON (``--json --out docs/results/NAME.json``, or its own
   result file) and commit that JSON;
2. add a module ``tools/report_sections/TOPIC.py`` with a function registered by :func:`section`::

       from tools.report import section

       @section("vibration", "N/rev vibratory hub loads", order=60,
                inputs={"vib": ("docs/results/vibration.json",
                                "helisim vibration --json --out docs/results/vibration.json")})
       def _vibration(r):
           cases = r.get("vib", "cases")
           r.headline("4/rev vertical hub load, 80 kn", r.num(cases[1]["Z_4rev_N"], ".0f", " N"))
           table = r.table(["case", "4/rev Z [N]"], [(c["name"], r.num(c["Z_4rev_N"], ".0f")) for c in cases])
           fig = r.figure("spectrum", _draw_spectrum, {"cases": cases}, "N/rev hub loads against speed")
           return table + "\\n\\n" + fig

   ``r`` is a :class:`Render`: ``r.json(key)`` is an input document, ``r.get(key, "a.b.0.c")`` a value in
   it (a missing key is an error naming the file and the key), ``r.num`` / ``r.table`` format numbers and
   tables, ``r.figure(name, draw, data, caption)`` draws ``draw(data) -> matplotlib Figure`` (``data``
   JSON-able: it is what the figure's digest covers, so pass only what is plotted, and plot only from
   it) and returns the markdown that shows it, ``r.headline(label, value)`` adds a row to the README's
   headline table linking to the section;
3. run ``helisim report`` and commit ``docs/validation.md``, ``docs/figures/`` and ``README.md``.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import math
import os
import pkgutil
import struct
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from rotor_db.atomic import atomic_write_bytes

__all__ = ["section", "Section", "Render", "render_report", "check_report", "write_report", "SECTIONS",
           "BEGIN_HEADLINE", "END_HEADLINE", "ReportInputError", "add_arguments", "run"]

DEFAULT_OUT = "docs/validation.md"
DEFAULT_README = "README.md"
BEGIN_HEADLINE = "<!-- BEGIN helisim report: headline -->"
END_HEADLINE = "<!-- END helisim report: headline -->"
DIGEST_KEY = "helisim-report-digest"
FIGURE_DPI = 100
_DIGEST_VERSION = "helisim-report-figure-1"


class ReportInputError(ValueError):
    """A result file of the report is missing or lacks what a section needs (the message names both)."""


@dataclass(frozen=True)
class Section:
    """A registered section: ``name`` (its anchor and the stem of its figures), ``title``, ``inputs``
    (key -> (repo-relative path, the command that writes it)), ``render(Render) -> markdown``, ``order``."""

    name: str
    title: str
    inputs: dict
    render: Callable
    order: int = 100


SECTIONS: dict[str, Section] = {}


def section(name: str, title: str, inputs: dict, order: int = 100):
    """Register the decorated ``render(r: Render) -> str`` as a section of the report (module docstring)."""
    if not name or any(c not in "abcdefghijklmnopqrstuvwxyz0123456789-" for c in name):
        raise ValueError(f"report section name {name!r}: use lower-case letters, digits and '-'")

    def deco(fn):
        if name in SECTIONS and SECTIONS[name].render is not fn:
            raise ValueError(f"report section {name!r} is registered twice "
                             f"({SECTIONS[name].render.__module__} and {fn.__module__})")
        SECTIONS[name] = Section(name, title, dict(inputs), fn, order)
        return fn

    return deco


def load_sections() -> list[Section]:
    """Import every module of ``tools/report_sections/`` and return the sections in report order."""
    import tools.report_sections as pkg

    for mod in sorted(m.name for m in pkgutil.iter_modules(pkg.__path__)):
        importlib.import_module(f"tools.report_sections.{mod}")
    return sorted(SECTIONS.values(), key=lambda s: (s.order, s.name))


# ============================================================================ rendering
@dataclass
class Figure:
    """A figure of the report: ``path`` relative to the markdown's directory, its PNG ``digest`` and a
    ``make()`` that draws it."""

    path: str
    digest: str
    make: Callable


@dataclass
class Rendering:
    """What a report renders to: the markdown, the figures, the README headline block."""

    markdown: str
    figures: list[Figure]
    headline: str
    inputs: list[str] = field(default_factory=list)


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


class Render:
    """What a section function gets (module docstring): its input documents and the formatters."""

    def __init__(self, sec: Section, docs: dict, figures_dir: str):
        self.section = sec
        self._docs = docs
        self._figures_dir = figures_dir
        self.figures: list[Figure] = []
        self.headlines: list[tuple[str, str]] = []

    # ------------------------------------------------------------------ inputs
    def json(self, key: str):
        """The input document ``key`` of the section."""
        if key not in self._docs:
            raise ReportInputError(f"report section {self.section.name!r}: no input {key!r} "
                                   f"(declared: {sorted(self._docs)})")
        return self._docs[key][1]

    def path(self, key: str) -> str:
        """The repo-relative path of input ``key``."""
        self.json(key)
        return self._docs[key][0]

    def get(self, key: str, dotted: str, default=...):
        """The value at ``dotted`` (``"a.b.0.c"``: keys and list indices) in input ``key``; without a
        ``default``, a missing one raises :class:`ReportInputError` naming the file and the key."""
        node = self.json(key)
        done = []
        for part in dotted.split("."):
            try:
                node = node[int(part)] if isinstance(node, list) else node[part]
            except (KeyError, IndexError, ValueError, TypeError):
                if default is not ...:
                    return default
                where = ".".join(done) or "the top level"
                raise ReportInputError(
                    f"{self._docs[key][0]}: no {part!r} under {where} (report section "
                    f"{self.section.name!r} needs {dotted!r}; the file is written by "
                    f"`{self.section.inputs[key][1]}`)") from None
            done.append(part)
        return node

    # ------------------------------------------------------------------ formatting
    @staticmethod
    def num(v, fmt: str = ".3g", unit: str = "") -> str:
        """``v`` formatted with ``fmt`` (and ``unit``); ``-`` for None, NaN or a non-number."""
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and math.isnan(v)):
            return "-"
        return f"{v:{fmt}}{unit}"

    @staticmethod
    def table(headers, rows, align=None) -> str:
        """A markdown table; ``align`` a string of ``l``/``r`` per column (default: first left, rest
        right)."""
        headers = [str(h) for h in headers]
        align = align or ("l" + "r" * (len(headers) - 1))
        esc = lambda c: str(c).replace("|", "\\|").replace("\n", " ")  # noqa: E731
        lines = ["| " + " | ".join(esc(h) for h in headers) + " |",
                 "|" + "|".join(":---" if a == "l" else "---:" for a in align) + "|"]
        for row in rows:
            if len(row) != len(headers):
                raise ValueError(f"table row {row!r} has {len(row)} cells, the header {len(headers)}")
            lines.append("| " + " | ".join(esc(c) for c in row) + " |")
        return "\n".join(lines)

    def headline(self, label: str, value: str) -> None:
        """A row of the README's headline table, linking to this section."""
        self.headlines.append((label, value))

    def figure(self, name: str, draw: Callable, data, caption: str, code: tuple = ()) -> str:
        """Register the figure ``draw(data)`` (a ``matplotlib.figure.Figure``) as
        ``figures/<section>-<name>.png`` and return its markdown. ``code``: further functions or modules
        the drawing relies on (their source goes into the digest with ``draw``'s)."""
        if not name or any(c not in "abcdefghijklmnopqrstuvwxyz0123456789-_" for c in name):
            raise ValueError(f"figure name {name!r}: use lower-case letters, digits, '-' and '_'")
        payload = json.loads(_canonical(data))  # the figure sees exactly what its digest covers
        h = hashlib.sha256()
        h.update(_DIGEST_VERSION.encode() + b"\0" + str(FIGURE_DPI).encode() + b"\0")
        h.update(_canonical(payload).encode() + b"\0")
        for obj in (draw, *code):
            h.update(inspect.getsource(obj).encode() + b"\0")
        rel = f"{self._figures_dir}/{self.section.name}-{name}.png"
        if any(f.path == rel for f in self.figures):
            raise ValueError(f"report section {self.section.name!r}: figure {name!r} registered twice")
        self.figures.append(Figure(rel, h.hexdigest(), lambda: draw(payload)))
        return f"![{caption}]({rel})\n\n*{caption}*"


def _load_inputs(sec: Section, root: Path) -> dict:
    docs = {}
    for key, spec in sec.inputs.items():
        rel, command = spec
        p = root / rel
        if not p.is_file():
            raise ReportInputError(f"{rel}: not found (report section {sec.name!r}); it is written by "
                                   f"`{command}`")
        try:
            docs[key] = (rel, json.loads(p.read_text(encoding="utf-8")))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ReportInputError(f"{rel}: not valid JSON ({e}; report section {sec.name!r})") from None
    return docs


def render_report(root=None, out: str = DEFAULT_OUT, readme: str = DEFAULT_README,
                  sections: list[Section] | None = None) -> Rendering:
    """Render the report of the results under ``root`` (default: the current directory, a checkout of the
    repository) into memory."""
    root = Path(root) if root is not None else Path.cwd()
    sections = load_sections() if sections is None else sections
    figures_dir = "figures"
    parts, figs, heads, inputs = [], [], [], []
    for sec in sections:
        docs = _load_inputs(sec, root)
        inputs += [rel for rel, _ in docs.values()]
        r = Render(sec, docs, figures_dir)
        body = sec.render(r).strip("\n")
        srcs = "; ".join(f"`{rel}` (written by `{sec.inputs[k][1]}`)" for k, (rel, _) in docs.items())
        parts.append(f'<a id="{sec.name}"></a>\n\n## {sec.title}\n\n*From {srcs}.*\n\n{body}\n')
        figs += r.figures
        heads += [(label, value, sec.name, sec.title) for label, value in r.headlines]
    toc = "\n".join(f"- [{s.title}](#{s.name})" for s in sections)
    md = (
        "<!-- Generated by `helisim report` from the result files named in each section. Do not edit: "
        "rerun the command that writes a result, then `helisim report`. -->\n\n"
        "# Validation and benchmarks\n\n"
        "Every table and figure here is rendered by `helisim report` from a machine-readable result "
        "committed in the repository; each section names its result file and the command that writes it. "
        "`helisim report --check` (run in CI) fails when this page is not what the results give.\n\n"
        f"{toc}\n\n" + "\n".join(parts)
    )
    link = os.path.relpath(root / out, (root / readme).parent).replace(os.sep, "/")
    head = Render.table(["result", "value", "in full"],
                        [(label, value, f"[{title}]({link}#{name})") for label, value, name, title in heads],
                        align="lrl")
    headline = f"{BEGIN_HEADLINE}\n{head}\n{END_HEADLINE}"
    return Rendering(md, figs, headline, inputs)


# ============================================================================ files
def png_text(data: bytes) -> dict:
    """The ``tEXt`` / ``iTXt`` chunks of a PNG (keyword -> text); {} if ``data`` is not a PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return {}
    out, i = {}, 8
    while i + 8 <= len(data):
        (n,), kind = struct.unpack(">I", data[i:i + 4]), data[i + 4:i + 8]
        body = data[i + 8:i + 8 + n]
        if kind == b"tEXt" and b"\0" in body:
            k, v = body.split(b"\0", 1)
            out[k.decode("latin-1")] = v.decode("latin-1")
        elif kind == b"iTXt" and b"\0" in body:
            k, rest = body.split(b"\0", 1)
            if rest[:1] == b"\0":  # uncompressed: flag, method, language\0, translated keyword\0, text
                _, _, tail = rest[2:].partition(b"\0")
                _, _, text = tail.partition(b"\0")
                out[k.decode("latin-1")] = text.decode("utf-8")
        elif kind == b"IEND":
            break
        i += 12 + n
    return out


def _figure_png(fig: Figure) -> bytes:
    import matplotlib.style

    from sim.plots import png_bytes

    with matplotlib.style.context("default"):
        f = fig.make()
        return png_bytes(f, metadata={DIGEST_KEY: fig.digest, "Title": Path(fig.path).stem}, dpi=FIGURE_DPI)


def _with_headline(text: str, block: str, where: str) -> str:
    b, e = text.find(BEGIN_HEADLINE), text.find(END_HEADLINE)
    if b < 0 or e < 0 or e < b or text.count(BEGIN_HEADLINE) != 1 or text.count(END_HEADLINE) != 1:
        raise ReportInputError(
            f"{where}: needs exactly one headline block, the lines {BEGIN_HEADLINE!r} and {END_HEADLINE!r} "
            f"(in this order) where the table goes")
    return text[:b] + block + text[e + len(END_HEADLINE):]


def _first_difference(a: str, b: str) -> str:
    la, lb = a.splitlines(), b.splitlines()
    for n, (x, y) in enumerate(zip(la, lb, strict=False), 1):
        if x != y:
            col = next((i for i, (p, q) in enumerate(zip(x, y, strict=False)) if p != q), min(len(x), len(y)))
            lo = max(0, col - 30)
            return (f"line {n}, column {col + 1}: committed ...{x[lo:col + 40]!r}..., "
                    f"fresh ...{y[lo:col + 40]!r}...")
    return f"committed {len(la)} lines, fresh {len(lb)} lines"


def check_report(root=None, out: str = DEFAULT_OUT, readme: str = DEFAULT_README,
                 sections: list[Section] | None = None) -> list[str]:
    """The differences between the committed report and a fresh rendering (empty: up to date)."""
    root = Path(root) if root is not None else Path.cwd()
    ren = render_report(root, out, readme, sections)
    diffs = []
    md_path = root / out
    if not md_path.is_file():
        diffs.append(f"{out}: missing")
    else:
        committed = md_path.read_text(encoding="utf-8")
        if committed != ren.markdown:
            diffs.append(f"{out}: differs from a fresh rendering "
                         f"({_first_difference(committed, ren.markdown)})")
    for fig in ren.figures:
        rel = (Path(out).parent / fig.path).as_posix()
        p = root / rel
        if not p.is_file():
            diffs.append(f"{rel}: missing")
            continue
        stored = png_text(p.read_bytes()).get(DIGEST_KEY)
        if stored != fig.digest:
            diffs.append(f"{rel}: stale (digest {str(stored)[:12]}... in the file, {fig.digest[:12]}... "
                         f"from the results and the plotting code)")
    rd = root / readme
    if not rd.is_file():
        diffs.append(f"{readme}: missing")
    else:
        text = rd.read_text(encoding="utf-8")
        try:
            fresh = _with_headline(text, ren.headline, readme)
        except ReportInputError as e:
            diffs.append(str(e))
            fresh = text
        if fresh != text:
            diffs.append(f"{readme}: the headline block differs from a fresh rendering "
                         f"({_first_difference(text, fresh)})")
    return diffs


def write_report(root=None, out: str = DEFAULT_OUT, readme: str = DEFAULT_README,
                 sections: list[Section] | None = None) -> list[str]:
    """Render and write the report; returns the files written (a figure only if its digest changed)."""
    root = Path(root) if root is not None else Path.cwd()
    ren = render_report(root, out, readme, sections)
    rd = root / readme
    if not rd.is_file():
        raise ReportInputError(f"{readme}: not found (the headline block goes into it)")
    readme_text = rd.read_text(encoding="utf-8")
    new_readme = _with_headline(readme_text, ren.headline, readme)
    written = []
    md_path = root / out
    md_path.parent.mkdir(parents=True, exist_ok=True)
    if not md_path.is_file() or md_path.read_text(encoding="utf-8") != ren.markdown:
        atomic_write_bytes(md_path, ren.markdown.encode("utf-8"))
        written.append(out)
    for fig in ren.figures:
        rel = (Path(out).parent / fig.path).as_posix()
        p = root / rel
        if p.is_file() and png_text(p.read_bytes()).get(DIGEST_KEY) == fig.digest:
            continue
        p.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(p, _figure_png(fig))
        written.append(rel)
    if new_readme != readme_text:
        atomic_write_bytes(rd, new_readme.encode("utf-8"))
        written.append(readme)
    return written


# ============================================================================ command
def add_arguments(p) -> None:
    p.description = ("render docs/validation.md, its figures (docs/figures/) and the README's headline table "
                     "from the committed result JSON files (no model is run)")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="FILE.md",
                   help=f"the report, relative to --root (default {DEFAULT_OUT}); its figures go to "
                        f"figures/ beside it")
    p.add_argument("--check", action="store_true",
                   help="write nothing; exit 1 if the committed report, figures or README block differ "
                        "from a fresh rendering (figures by the digest of their data and code, not pixels)")
    p.add_argument("--readme", default=DEFAULT_README, metavar="FILE.md",
                   help=f"the file holding the headline block, relative to --root (default {DEFAULT_README})")
    p.add_argument("--root", default=None, metavar="DIR",
                   help="the repository checkout the result files are read from and the report written to "
                        "(default: the current directory)")


def run(args) -> int:
    root = Path(args.root) if args.root else Path.cwd()
    if not str(args.out).endswith(".md"):
        raise ValueError(f"--out {args.out!r}: the report is markdown (FILE.md)")
    if args.check:
        diffs = check_report(root, args.out, args.readme)
        if diffs:
            print(f"helisim report --check: {len(diffs)} difference(s) between the committed report and the "
                  f"results:", file=sys.stderr)
            for d in diffs:
                print(f"  - {d}", file=sys.stderr)
            print("rerun the command that wrote the changed result (if any), then `helisim report`, and "
                  "commit the report, its figures and README.md", file=sys.stderr)
            return 1
        print(f"helisim report --check: {args.out}, its figures and the {args.readme} headline block are "
              f"up to date")
        return 0
    written = write_report(root, args.out, args.readme)
    print(f"helisim report: {len(written)} file(s) written" + (": " + ", ".join(written) if written else
                                                               " (everything up to date)"))
    return 0


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(prog="python -m tools.report")
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        return run(args)
    except ValueError as e:
        print(f"report: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""MkDocs hook: the site's pages generated from the code, so they cannot go stale.

Registered in mkdocs.yml (``hooks:``). At every build it adds these pages:

- ``cli.md``: ``pmplan --help`` and every subcommand's ``--help``, rendered by the
  argparse parsers of ``pmplan.cli.app.build_parser`` (80 columns, as a terminal shows them);
- ``problem-file.md``: problems/README.md (the format, every key with unit and default),
  the known keys of ``pmplan.planning.problem_file``, and a shipped problem file;
- ``robot-file.md``: per registered mechanism, its coordinates, the sections and keys
  its robot-file loader accepts (kind, unit, range from ``pmplan.mechanisms.files.RANGES``),
  its loader's own description, and its shipped preset files;
- ``studies.md``: studies/README.md (study files for ``pmplan sweep``);
- ``changelog.md``: CHANGELOG.md.

Links between the repository's Markdown files are written for the repository (e.g.
``[studies/README.md](../studies/README.md)`` in docs/, ``[model](../docs/model.md)`` in
problems/README.md); in the site they are rewritten to the pages that hold those files.
A link to any other file outside docs/ stays as written, and MkDocs reports it.

It refuses, as a warning (an error with ``--strict``), any link or image in a page that
points outside the repository: a ``file:`` URL or an absolute filesystem path.

Plain-text units in brackets, "over [0, T] [s]", are Markdown's reference links to an id
"s"; in pages and docstrings (``UnitBrackets``, a griffe extension that mkdocs.yml gives
mkdocstrings) the second bracket is escaped, so the text renders as written.
"""

from __future__ import annotations

import contextlib
import html
import importlib
import logging
import os
import posixpath
import re
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import griffe
from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files
from mkdocs.structure.pages import Page

log = logging.getLogger("mkdocs.hooks.pmplan")

#: The repository's root (mkdocs.yml's folder).
ROOT = Path(__file__).resolve().parent.parent
#: Width of the rendered --help texts [columns].
HELP_COLUMNS = 80
#: The problem file shown whole on the problem-file page.
EXAMPLE_PROBLEM = "problems/paper_min_time.toml"
#: The unit and meaning of each kind of robot-file value (pmplan.mechanisms.files).
KINDS = {
    "length": ("m", "a positive length"),
    "mass": ("kg", "a positive mass"),
    "inertia": ("kg m²", "3 principal moments about the mass centre, body axes, > 0"),
    "vec3": ("m", "a point: 3 coordinates"),
    "range": ("", "[lower, upper], lower < upper"),
    "nonnegative": ("m/s²", "a number ≥ 0"),
    "modulus": ("Pa", "a positive modulus"),
    "area_moment": ("m⁴", "a positive second moment of area"),
    "string": ("–", "text"),
}
#: The RANGES entry that bounds each kind (files.RANGES: smallest, largest |value|).
RANGE_OF = {"vec3": "position", "nonnegative": "gravity", "range": "position"}
#: Repository files outside docs/ that the site holds, by the page that holds them.
INCLUDED = {
    "problems/README.md": "problem-file.md",
    "studies/README.md": "studies.md",
    "CHANGELOG.md": "changelog.md",
}

#: "[a] [b]": a bracketed text, one blank (space, tab, newline), another bracket.
_UNIT_PAIR = re.compile(r"\]([ \t\n])\[")
#: Code spans (escaping is not done inside them).
_CODE_SPAN = re.compile(r"(`+)(?:.|\n)*?(?<!`)\1(?!`)")
#: An inline link or image target: "](target)" or "](target "title")".
_LINK = re.compile(r"\]\(([^)\s]+)((?:\s+\"[^\"]*\")?)\)")


def _outside_code(text: str, change: Any) -> str:
    """Apply change(str) -> str to the text outside fenced blocks, indented code and code
    spans."""
    out: list[str] = []
    fence: str | None = None
    block: list[str] = []

    def flush() -> None:
        chunk = "".join(block)
        pieces, last = [], 0
        for m in _CODE_SPAN.finditer(chunk):
            pieces += [change(chunk[last : m.start()]), m.group(0)]
            last = m.end()
        out.append("".join(pieces) + change(chunk[last:]))
        block.clear()

    for line in text.splitlines(keepends=True):
        stripped = line.lstrip()
        marker = stripped[:3]
        if fence is None and marker in ("```", "~~~"):
            flush()
            fence = marker
            out.append(line)
        elif fence is not None:
            out.append(line)
            if stripped.startswith(fence):
                fence = None
        elif line.startswith("    ") or line.startswith("\t"):
            flush()
            out.append(line)
        else:
            block.append(line)
    flush()
    return "".join(out)


def escape_unit_brackets(text: str) -> str:
    """Escape the second bracket of every "[a] [b]" outside code (see the module doc)."""
    return _outside_code(text, lambda t: _UNIT_PAIR.sub(r"]\1\\[", t))


def site_links(text: str, source: Path, page_uri: str) -> str:
    """Links of source (a Markdown file of the repository) rewritten for page_uri: to a
    file under docs/ or one of INCLUDED, relative to the page; others unchanged."""
    docs = ROOT / "docs"
    page_dir = posixpath.dirname(page_uri)

    def fix(m: re.Match[str]) -> str:
        target, title = m.group(1), m.group(2)
        if re.match(r"[a-zA-Z][a-zA-Z0-9+.-]*:|#|/", target):
            return m.group(0)
        path, _, anchor = target.partition("#")
        real = (source.parent / path).resolve()
        try:
            rel = real.relative_to(ROOT).as_posix()
        except ValueError:
            return m.group(0)
        if rel in INCLUDED:
            uri = INCLUDED[rel]
        elif real.is_relative_to(docs):
            uri = real.relative_to(docs).as_posix()
        else:
            return m.group(0)
        new = posixpath.relpath(uri, page_dir or ".") + (f"#{anchor}" if anchor else "")
        return f"]({new}{title})"

    return _outside_code(text, lambda t: _LINK.sub(fix, t))


def _included(rel: str) -> str:
    """A repository file that the site holds, its links rewritten for its page."""
    return site_links((ROOT / rel).read_text(encoding="utf-8"), ROOT / rel, INCLUDED[rel])


class UnitBrackets(griffe.Extension):
    """Griffe extension: escape "[a] [b]" pairs in every docstring (see the module doc)."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = escape_unit_brackets(obj.docstring.value)


@contextlib.contextmanager
def _columns(n: int) -> Iterator[None]:
    """argparse wraps to $COLUMNS: fix it while the help texts are formatted."""
    old = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = str(n)
    try:
        yield
    finally:
        if old is None:
            del os.environ["COLUMNS"]
        else:
            os.environ["COLUMNS"] = old


def _fence(text: str, lang: str = "text") -> str:
    return f"```{lang}\n{text.rstrip()}\n```\n"


def _docstring_text(doc: str | None) -> str:
    """A module docstring as Markdown: RST's ``::`` literal blocks become plain text blocks."""
    text = (doc or "").strip()
    return text.replace("::\n", ":\n")


def cli_page() -> str:
    """The command-line reference: the exit statuses and every parser's --help."""
    import argparse

    from pmplan.cli import app

    with _columns(HELP_COLUMNS):
        parser = app.build_parser()
        subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        out = [
            "# Command line (generated)\n",
            "This page is generated at every build from the argparse parsers of",
            "`pmplan.cli.app.build_parser`: it is what `pmplan COMMAND --help` prints.\n",
            "## Errors and exit statuses\n",
            _docstring_text(app.__doc__) + "\n",
            "| status | meaning |",
            "|---|---|",
            f"| {app.EXIT_OK} | done |",
            f"| {app.EXIT_FAILED} | failed: a solve, a check or a verification did not succeed |",
            f"| {app.EXIT_BAD_INPUT} | bad input: a file, a value, an argument, an output place |",
            f"| {app.EXIT_INTERRUPTED} | interrupted (Ctrl-C, SIGINT) |\n",
            "## pmplan\n",
            _fence(parser.format_help()),
        ]
        for name in app.COMMANDS:
            out += [f"## pmplan {name}\n", _fence(subparsers.choices[name].format_help())]
    return "\n".join(out)


def _known_keys() -> tuple[list[str], dict[str, set[str]]]:
    from pmplan.planning import problem_file

    return sorted(problem_file._TOP), problem_file._SECTIONS


def problem_page() -> str:
    """problems/README.md, the loader's known keys, and one shipped problem file."""
    readme = _included("problems/README.md")
    top, sections = _known_keys()
    tables = sorted(set(top) & set(sections)) + ["ipopt", "design"]
    out = [
        readme.rstrip() + "\n",
        "## Every key the loader knows (generated)\n",
        "From `pmplan.planning.problem_file` at this build; any other key is an error.\n",
        "| section | keys |",
        "|---|---|",
        "| top level | " + ", ".join(f"`{k}`" for k in top if k not in tables) + " |",
    ]
    for name in sorted(sections):
        keys = ", ".join(f"`{k}`" for k in sorted(sections[name]))
        out.append(f"| `[{name}]` | {keys} |")
    out += [
        "| `[ipopt]` | the solver's own options (IPOPT's, fatrop's with "
        '`solver = "fatrop"`, CasADi sqpmethod\'s with `solver = "sqp"`), checked by the '
        "solver at load |",
        "| `[design]` | co-design: the robot-file keys a solve may vary (see `[design]` above) |\n",
        f"## A complete problem file: `{EXAMPLE_PROBLEM}`\n",
        _fence((ROOT / EXAMPLE_PROBLEM).read_text(encoding="utf-8"), "toml"),
        "Every file under `problems/` is loaded and validated by `tests/test_problem_files.py`.\n",
    ]
    return "\n".join(out)


def _preset_mechanisms() -> dict[str, list[Path]]:
    """Shipped robot files by the mechanism they declare."""
    from pmplan.mechanisms import DEFAULT_MECHANISM
    from pmplan.model.presets import PRESETS, preset_path

    out: dict[str, list[Path]] = {}
    for name in PRESETS:
        path = preset_path(name)
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        out.setdefault(data.get("mechanism", DEFAULT_MECHANISM), []).append(path)
    return out


def _kind_cell(mech: Any, section: str, key: str, kind: str) -> tuple[str, str, str]:
    """(unit, meaning, allowed magnitude) of one robot-file key."""
    from pmplan.mechanisms.files import RANGES

    unit, meaning = KINDS.get(kind, ("?", kind))
    if kind == "range":
        by_name = {c.name: c.unit for c in (*mech.eta, *mech.actuators)}
        unit = by_name.get(key, mech.actuators[0].unit if section == "strokes" else "")
    limits = RANGES.get(RANGE_OF.get(kind, kind))
    if limits is None:
        return unit, meaning, "–"
    lo, hi = limits[0], limits[1]
    return unit, meaning, f"≤ {hi:g}" if lo == 0.0 else f"{lo:g} … {hi:g}"


def robot_page() -> str:
    """Per registered mechanism: coordinates, robot-file sections and keys, presets."""
    from pmplan.mechanisms import DEFAULT_MECHANISM, MECHANISMS

    presets = _preset_mechanisms()
    out = [
        "# Robot files (generated)\n",
        "A robot file (TOML, SI units) gives one machine's geometry and mass properties.",
        "Its `mechanism` key names the mechanism it declares (default "
        f'`"{DEFAULT_MECHANISM}"`); every number must be finite and within the range of its',
        "kind, unknown sections and keys are errors, and every error names the file, the key",
        "and the value on one line (`ConfigError`). A problem file's `robot` key takes a",
        "preset's name or a robot file's path; `pmplan.Robot.preset(NAME)` and",
        "`pmplan.Robot.from_file(PATH)` load them in Python.\n",
        "This page is generated at every build from each registered mechanism",
        "(`pmplan.mechanisms.MECHANISMS`) and its loader's section tables.\n",
    ]
    for name in sorted(MECHANISMS):
        mech = MECHANISMS[name]
        if not type(mech).__module__.startswith("pmplan.mechanisms."):
            continue  # registered by a user (or a test) in this process: not pmplan's own
        module = importlib.import_module(type(mech).__module__)
        params = importlib.import_module(type(mech).__module__ + ".params")
        required = getattr(params, "_REQUIRED", None)
        optional = getattr(params, "_OPTIONAL", None)
        if required is None or optional is None:
            log.warning("robot-file page: %s has no _REQUIRED/_OPTIONAL tables", params.__name__)
            continue
        title = getattr(mech, "title", name)
        out += [
            f'## {title}: `mechanism = "{name}"`\n',
            _docstring_text(module.__doc__) + "\n",
            "| coordinates | names and units |",
            "|---|---|",
        ]
        for label, coords in (
            ("task η (planned)", mech.eta),
            ("actuators q (forces f)", mech.actuators),
            ("parasitic (follow from η)", mech.parasitic),
        ):
            cells = ", ".join(f"{c.name} [{c.unit}]" for c in coords) or "none"
            out.append(f"| {label} | {cells} |")
        out += [
            "",
            f"Over-constrained: {'yes' if mech.over_constrained else 'no'}. "
            f"Analyses: {', '.join(sorted(mech.analyses))}.\n",
            "### Sections and keys\n",
            "| section | key | unit | value | \\|value\\| in that unit | |",
            "|---|---|---|---|---|---|",
        ]
        for tables, need in ((required, "required"), (optional, "optional")):
            for section, spec in tables.items():
                for key, kind in spec.items():
                    unit, meaning, where = _kind_cell(mech, section, key, kind)
                    out.append(
                        f"| `[{section}]` | `{key}` | {unit} | {meaning} | {where} | {need} |"
                    )
        out += [
            "",
            f"### What its loader says (`{params.__name__}`)\n",
            _fence(_docstring_text(params.__doc__)),
        ]
        if getattr(mech, "design_keys", None):
            keys = ", ".join(f"`{k}` [{u}]" for k, u in mech.design_keys.items())
            out.append(f"Keys a design study may vary: {keys}.\n")
        for path in presets.get(name, []):
            out += [
                f"### Preset `{path.stem}`\n",
                f'`robot = "{path.stem}"` in a problem file, `Robot.preset("{path.stem}")`:\n',
                _fence(path.read_text(encoding="utf-8"), "toml"),
            ]
    return "\n".join(out)


def studies_page() -> str:
    return _included("studies/README.md")


def changelog_page() -> str:
    return _included("CHANGELOG.md")


PAGES = {
    "cli.md": cli_page,
    "problem-file.md": problem_page,
    "robot-file.md": robot_page,
    "studies.md": studies_page,
    "changelog.md": changelog_page,
}


def on_files(files: Files, config: MkDocsConfig) -> Files:
    for uri, make in PAGES.items():
        if files.get_file_from_path(uri) is not None:
            log.warning("generated page %s also exists in docs/: remove one", uri)
            continue
        files.append(File.generated(config, uri, content=make()))
    return files


def on_page_markdown(markdown: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    if page.file.src_uri not in PAGES:
        markdown = site_links(markdown, ROOT / "docs" / page.file.src_uri, page.file.src_uri)
    return escape_unit_brackets(markdown)


#: href/src values that point outside the repository.
_OUTSIDE = re.compile(r"""(?:href|src)\s*=\s*["'](file:[^"']*|/(?!/)[^"']*)["']""")


def on_page_content(html_text: str, page: Page, config: MkDocsConfig, files: Files) -> str:
    for target in _OUTSIDE.findall(html_text):
        log.warning(
            "page %s links to %s, outside the repository", page.file.src_uri, html.unescape(target)
        )
    return html_text

"""Sphinx extension for the confine-env site: docstring specs as MyST pages.

A MyST page that contains the block

    ```{docstring} confine_env.envs.single.ConfineEnv
    ```

gets, in its place, the docstring of that object (``inspect.getdoc``), read as MyST markdown.
The specs in the code (the ``ConfineEnv`` class docstring, the ``multi_leader_v1`` module
docstring) are markdown with ``## Heading`` sections and pipe tables, so the page *is* the
docstring, never a copy. The substitution happens on ``source-read``, before MyST parses the
page, so the docstring's headings become sections of the page. On the way in:

* doctest lines (``>>>`` and their output) become ``pycon`` code blocks, and an inline
  literal that spans lines is joined into one line;
* reST roles (``:class:`~confine_env.core.params.Scenario```) become MyST roles;
* equation labels (``eq:MainSys``) link to the table of equation labels, and ``PAPER-NOTES``
  or "docs: notes on the paper" links to the errata, both on the page "Notes on the paper".

Each page depends on its module's source file, so an incremental build redoes it when the code
changes. In the API reference (autodoc), a docstring that is such a spec is cut to its summary
line and a link to its page, because it is markdown, not reST; in the other docstrings, pipe
tables and ``##`` headings are turned into reST and equation labels are linked.
"""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

DIRECTIVE = re.compile(r"^```\{docstring\}[ \t]+(\S+)[ \t]*\n```[ \t]*$", re.M)
ROLE = re.compile(r":(?:py:)?(class|mod|func|meth|attr|data|obj|exc|const|ref|doc):`([^`]+)`")
CODE = re.compile(r"(\{[\w:-]+\}`[^`]*`|``.+?``|`[^`]+`)")
EQ_LABEL = re.compile(r"(?<![\w:])eq:([A-Za-z][A-Za-z0-9]*)")
# the notes cited the old way (PAPER-NOTES) or the new ("docs: notes on the paper")
PAPER_NOTES = re.compile(r"\bPAPER-NOTES(?:\.md)?\b|(?:\bdocs: )?\bnotes on the paper\b", re.I)

EQUATIONS_TARGET = "equation-labels"
ERRATA_TARGET = "paper-errata"


def resolve(name: str):
    """The object a dotted name denotes: a module, or an attribute path inside one."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(f"cannot import {name!r}")


def _inline(text: str) -> str:
    """Roles to MyST, then links for equation labels and PAPER-NOTES outside code spans."""
    def role(m: re.Match) -> str:
        name = m[1] if m[1] in ("ref", "doc") else "py:" + m[1]
        return f"{{{name}}}`{m[2]}`"

    text = ROLE.sub(role, text)
    pieces = CODE.split(text)
    for i in range(0, len(pieces), 2):  # even pieces are outside code spans
        pieces[i] = EQ_LABEL.sub(rf"{{ref}}`eq:\1 <{EQUATIONS_TARGET}>`", pieces[i])
        pieces[i] = PAPER_NOTES.sub(f"{{ref}}`notes on the paper <{ERRATA_TARGET}>`", pieces[i])
    return "".join(pieces)


def docstring_to_myst(doc: str) -> str:
    """A markdown-ish docstring as MyST: doctests fenced, roles converted, labels linked."""
    out: list[str] = []
    lines = doc.splitlines()
    i = 0
    fence = None  # the opening fence of a code block in the docstring itself
    while i < len(lines):
        line = lines[i]
        stripped = line.lstrip()
        if fence is not None:
            out.append(line)
            if stripped.startswith(fence):
                fence = None
            i += 1
        elif stripped.startswith("```") or stripped.startswith("~~~"):
            fence = stripped[:3]
            out.append(line)
            i += 1
        elif stripped.startswith(">>>"):
            out.append("```pycon")
            while i < len(lines) and lines[i].strip():
                out.append(lines[i])
                i += 1
            out.append("```")
        else:
            # an inline literal may span lines, as reST allows; in markdown a continuation line
            # starting with "- " would open a list, so join the lines of an unclosed literal
            while line.count("``") % 2 == 1 and i + 1 < len(lines) and lines[i + 1].strip():
                i += 1
                line = f"{line} {lines[i].strip()}"
            out.append(_inline(line))
            i += 1
    return "\n".join(out) + "\n"


def _on_source_read(app, docname: str, source: list[str]) -> None:
    text = source[0]
    if "{docstring}" not in text:
        return

    def replace(match: re.Match) -> str:
        obj = resolve(match[1])
        doc = inspect.getdoc(obj)
        if not doc:
            raise ValueError(f"{docname}: {match[1]} has no docstring")
        try:
            src = inspect.getsourcefile(obj)
        except TypeError:
            src = None
        if src:
            app.env.note_dependency(src)
        return docstring_to_myst(doc)

    source[0] = DIRECTIVE.sub(replace, text)


def _spec_pages(srcdir: Path) -> dict[str, str]:
    """Object name -> docname, for every page that includes a docstring."""
    pages = {}
    for path in srcdir.rglob("*.md"):
        if "_build" in path.parts:
            continue
        for match in DIRECTIVE.finditer(path.read_text(encoding="utf-8")):
            pages[match[1]] = path.relative_to(srcdir).with_suffix("").as_posix()
    return pages


def _on_builder_inited(app) -> None:
    app.env.confine_spec_pages = _spec_pages(Path(app.srcdir))


TABLE_RULE = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
HTML_COMMENT = re.compile(r"^\s*<!--.*-->\s*$")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*$")


LIST_MARKER = re.compile(r"^([-*+]|\d+[.)]|#\.)(\s|$)")


def _cells(row: str) -> list[str]:
    """A pipe-table row's cells; a cell such as "-" would open a list in reST, so escape it."""
    cells = [c.strip() for c in row.strip().strip("|").split("|")]
    return ["\\" + c if LIST_MARKER.match(c) else c for c in cells]


def _inline_rst(text: str) -> str:
    """Equation labels and PAPER-NOTES as links, outside literals and roles (reST)."""
    pieces = re.split(r"(:[\w:]+:`[^`]*`|``.+?``|`[^`]+`_?)", text)
    for i in range(0, len(pieces), 2):
        pieces[i] = EQ_LABEL.sub(rf":ref:`eq:\1 <{EQUATIONS_TARGET}>`", pieces[i])
        pieces[i] = PAPER_NOTES.sub(f":ref:`notes on the paper <{ERRATA_TARGET}>`", pieces[i])
    return "".join(pieces)


def markdown_bits_to_rst(lines: list[str]) -> list[str]:
    """The markdown the project's docstrings use, in reST: pipe tables become ``list-table``,
    ``## Heading`` lines become rubrics, HTML comments (table markers) are dropped, and equation
    labels link to the notes on the paper. Everything else is left to reST (and napoleon)."""
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("|") and i + 1 < len(lines) and TABLE_RULE.match(lines[i + 1]):
            indent = line[: len(line) - len(line.lstrip())]
            rows = [_cells(line)]
            i += 2
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            if out and out[-1].strip():
                out.append("")
            out += [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
            for row in rows:
                for j, cell in enumerate(row):
                    out.append(f"{indent}   {'* -' if j == 0 else '  -'} {_inline_rst(cell) or '..'}".rstrip())
            out.append("")
            continue
        if HTML_COMMENT.match(line):
            i += 1
            continue
        heading = HEADING.match(line)
        if heading and not line.startswith(" "):
            if out and out[-1].strip():
                out.append("")
            out += [f".. rubric:: {heading[2]}", ""]
            i += 1
            continue
        out.append(_inline_rst(line))
        i += 1
    return out


def _on_autodoc_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    """API reference: a spec docstring is its summary and a link to its page; any other
    docstring has its markdown tables and headings turned into reST."""
    page = getattr(app.env, "confine_spec_pages", {}).get(name)
    if page is not None and lines:
        summary = lines[0]
        lines[:] = [summary, "", f"The full specification is the page :doc:`/{page}`, rendered from this docstring.",
                    ""]
        return
    inherited = _inherited_from_elsewhere(name, obj)
    if inherited is not None:
        lines[:] = [f"Inherited from ``{inherited}``; see its documentation.", ""]
        return
    lines[:] = markdown_bits_to_rst(lines)


OWN_PACKAGES = ("confine_env", "agents", "baselines", "benchmarks")


def _inherited_from_elsewhere(name: str, obj) -> str | None:
    """Where a member without a docstring of its own inherits one from a third-party class
    (``gymnasium.core.Env.step``), else None. Those docstrings follow their project's
    conventions, not ours, and are documented there."""
    if getattr(obj, "__doc__", None) is not None or "." not in name:
        return None
    owner_name, attr = name.rsplit(".", 1)
    try:
        owner = resolve(owner_name)
    except (ImportError, AttributeError):
        return None
    if not inspect.isclass(owner):
        return None
    for base in owner.__mro__[1:]:
        member = base.__dict__.get(attr)
        if member is not None and getattr(member, "__doc__", None):
            if base.__module__.split(".")[0] in OWN_PACKAGES:
                return None
            return f"{base.__module__}.{base.__qualname__}.{attr}"
    return None


def setup(app):
    app.connect("builder-inited", _on_builder_inited)
    app.connect("source-read", _on_source_read)
    app.connect("autodoc-process-docstring", _on_autodoc_docstring)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

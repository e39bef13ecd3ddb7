"""A reader for the plain CommonMark the netfeat pages use, for builds without MyST.

``docs/conf.py`` uses ``myst_parser`` when it is installed (the ``docs`` extra installs it). Without
it, this extension reads ``.md`` pages by translating them to reStructuredText and handing that to
Sphinx's own parser. It understands what the pages use and nothing more: ATX headings, paragraphs,
``*``/``-``/``1.`` lists (nested by indentation), fenced and indented code, MyST directive fences
(```` ```{name} argument ````, and ```` ```{eval-rst} ````), pipe tables, block images, HTML
comments, and inline code, emphasis and links. A link to another page (``[text](formats.md)``, or
a ``.rst`` page) becomes a ``:doc:`` reference, so a missing page fails ``sphinx-build -n``.
"""

from __future__ import annotations

import re
from typing import Any

from docutils.parsers.rst import Parser as RstParser

_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_FENCE = re.compile(r"^(\s*)(```+|~~~+)\s*(\{[\w-]+\}.*|[\w+-]*)\s*$")
_ITEM = re.compile(r"^(\s*)([*+-]|\d+[.)])\s+")
_TABLE_RULE = re.compile(r"^\s*\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
_IMAGE_LINE = re.compile(r"^\s*!\[([^\]]*)\]\(([^)\s]+)\)\s*$")
_CODE_SPAN = re.compile(r"(`+)(.+?)\1")
_LINK = re.compile(r"(!?)\[([^\]]+)\]\(([^)\s]+)\)")
#: Heading underline characters by Markdown level.
_UNDERLINE = "=-~^\"'"


def _escape_text(text: str) -> str:
    """Escape what reST reads as markup but Markdown does not (outside code spans)."""
    text = text.replace("\\|", "|").replace("|", "\\|")
    text = re.sub(r"(?<=\w)_(?=\W|$)", r"\\_", text)  # ``name_`` is a reST reference
    text = re.sub(r"(?<=\s)\*(?=\s)", r"\\*", text)  # a lone multiplication sign
    return text


def _link(match: re.Match[str]) -> str:
    bang, label, target = match.groups()
    if bang:
        return f"|{label}|"  # inline images are not used by the pages
    if target.startswith(("http://", "https://", "mailto:")):
        return f"`{label} <{target}>`__"
    page = target.split("#", 1)[0]
    if page.endswith((".md", ".rst")):
        return f":doc:`{label} <{page.rsplit('.', 1)[0]}>`"
    return label if not page else f"`{label} <{target}>`__"


def inline(text: str) -> str:
    """Markdown inline markup of one line to reST."""
    out, last = [], 0
    for match in _CODE_SPAN.finditer(text):
        out.append(_plain(text[last:match.start()]))
        code = match.group(2).strip()
        # reST ends inline markup only before a space or punctuation: glue with an escaped space.
        before = "\\ " if match.start() > 0 and text[match.start() - 1].isalnum() else ""
        after = "\\ " if match.end() < len(text) and text[match.end()].isalnum() else ""
        out.append(f"{before}``{code}``{after}" if code else "")
        last = match.end()
    out.append(_plain(text[last:]))
    return "".join(out)


def _plain(text: str) -> str:
    pieces, last = [], 0
    for match in _LINK.finditer(text):
        pieces.append(_escape_text(text[last:match.start()]))
        pieces.append(_link(match))
        last = match.end()
    pieces.append(_escape_text(text[last:]))
    return "".join(pieces)


def _cells(row: str) -> list[str]:
    row = row.strip()
    row = row[1:] if row.startswith("|") else row
    row = row[:-1] if row.endswith("|") and not row.endswith("\\|") else row
    cells, cur, in_code = [], "", False
    i = 0
    while i < len(row):
        ch = row[i]
        if ch == "\\" and i + 1 < len(row) and row[i + 1] == "|":
            cur += "|" if in_code else "\\|"  # GFM: an escaped pipe is a plain one, in code too
            i += 2
            continue
        if ch == "`":
            in_code = not in_code
        if ch == "|" and not in_code:
            cells.append(cur.strip())
            cur = ""
        else:
            cur += ch
        i += 1
    cells.append(cur.strip())
    return cells


def _table(rows: list[str], indent: str) -> list[str]:
    header, body = _cells(rows[0]), [_cells(r) for r in rows[2:]]
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for cells in [header, *body]:
        cells = (cells + [""] * len(header))[: len(header)]
        for j, cell in enumerate(cells):
            mark = "* -" if j == 0 else "  -"
            out.append(f"{indent}   {mark} {inline(cell)}".rstrip())
    out.append("")
    return out


def to_rst(source: str) -> str:
    """Translate one Markdown page to reStructuredText."""
    lines = source.splitlines()
    out: list[str] = []
    i = 0
    in_list = False
    while i < len(lines):
        line = lines[i]
        fence = _FENCE.match(line)
        if fence:
            indent, mark, lang = fence.groups()
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith(mark):
                j += 1
            body = [text[len(indent):] for text in lines[i + 1:j]]
            if lang == "{eval-rst}":  # MyST's raw reST block
                out += [""] + [f"{indent}{text}" for text in body]
            elif lang.startswith("{"):  # MyST's directive fence: ```{name} argument
                name, _, arg = lang[1:].partition("}")
                out += ["", f"{indent}.. {name}:: {arg.strip()}".rstrip()]
                out += [f"{indent}   {text}" if text.strip() else "" for text in body]
            else:
                out += ["", f"{indent}.. code-block:: {lang or 'text'}", ""]
                out += [f"{indent}   {text}" if text.strip() else "" for text in body]
            out.append("")
            i = j + 1
            continue
        if line.strip().startswith("<!--"):
            j = i
            while "-->" not in lines[j]:
                j += 1
            i = j + 1
            continue
        heading = _HEADING.match(line)
        if heading:
            title = inline(heading.group(2))
            out += ["", title, _UNDERLINE[len(heading.group(1)) - 1] * max(len(title), 4), ""]
            in_list = False
            i += 1
            continue
        if "|" in line and i + 1 < len(lines) and _TABLE_RULE.match(lines[i + 1]):
            j = i + 2
            while j < len(lines) and lines[j].strip().startswith("|"):
                j += 1
            indent = re.match(r"\s*", line).group(0)  # type: ignore[union-attr]
            out += [""] + _table(lines[i:j], indent)
            i = j
            continue
        image = _IMAGE_LINE.match(line)
        if image:
            out += ["", f".. image:: {image.group(2)}", f"   :alt: {image.group(1)}", ""]
            i += 1
            continue
        i, in_list = _flow_line(lines, i, out, in_list)
    return "\n".join(out) + "\n"


def _flow_line(lines: list[str], i: int, out: list[str], in_list: bool) -> tuple[int, bool]:
    """One paragraph, list or indented-code line; returns the next index and the list state."""
    line = lines[i]
    prev_blank = not out or not out[-1].strip()
    if not line.strip():
        out.append("")
        return i + 1, in_list
    item = _ITEM.match(line)
    if item:
        if not prev_blank:  # reST separates items (and nested lists) by blank lines
            out.append("")
        out.append(item.group(0) + inline(line[item.end():]))
        return i + 1, True
    if prev_blank and _indent(line) >= 4 and not in_list:
        j = i
        block = []
        while j < len(lines) and (not lines[j].strip() or _indent(lines[j]) >= 4):
            block.append(lines[j])
            j += 1
        out += [".. code-block:: text", ""] + block + [""]
        return j, False
    if in_list and _indent(line) == 0:
        if not prev_blank:
            out.append("")
        in_list = False
    elif in_list and prev_blank and _indent(line) == 0:
        in_list = False
    out.append(inline(line))
    return i + 1, in_list


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


class MarkdownParser(RstParser):
    """Sphinx source parser for ``.md``: translate to reST, then parse that."""

    supported = ("markdown", "md")

    def parse(self, inputstring: str, document: Any) -> None:
        super().parse(to_rst(inputstring), document)


def setup(app: Any) -> dict[str, Any]:
    app.add_source_suffix(".md", "markdown")
    app.add_source_parser(MarkdownParser)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

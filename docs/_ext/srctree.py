"""The source tree of docs/architecture.md, generated from src/netfeat so that it cannot go stale.

Every package and module under ``src/netfeat`` is one line: its path in the tree and the first
sentence of its docstring (read with :mod:`ast`; nothing is imported). The block between the
markers :data:`BEGIN` and :data:`END` in docs/architecture.md is this output;
``tests/test_architecture_doc.py`` fails when they differ, and ``python docs/_ext/srctree.py``
rewrites the block.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "netfeat"
DOC = ROOT / "docs" / "architecture.md"
BEGIN = "<!-- tree: generated from src/netfeat by docs/_ext/srctree.py (python docs/_ext/srctree.py rewrites it) -->"
END = "<!-- end of the generated tree -->"
#: A summary longer than this many characters is cut at a word and ends in "..." (the tree then
#: fits a 1,100-pixel window without scrolling).
WIDTH = 72


def summary(path: Path) -> str:
    """The first sentence of a module's docstring, on one line ("" without a docstring).

    Parameters
    ----------
    path : pathlib.Path
        A Python source file.

    Returns
    -------
    str
        The sentence, cut to :data:`WIDTH` characters.
    """
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    first = " ".join(doc.split("\n\n", 1)[0].split())
    # Plain text in a code block: :func:`~a.b` reads b, :mod:`a.b` reads a.b, ``x`` reads x.
    first = re.sub(r":[a-z]+:`(~?)([^`]*)`", lambda m: m.group(2).rsplit(".", 1)[-1] if m.group(1) else m.group(2), first)
    first = first.replace("``", "")
    sentence = re.split(r"(?<=\.)\s", first, maxsplit=1)[0] if first else ""
    if len(sentence) > WIDTH:
        sentence = sentence[:WIDTH].rsplit(" ", 1)[0] + " ..."
    return sentence


def _entries(folder: Path, depth: int) -> list[tuple[str, str]]:
    out: list[tuple[str, str]] = []
    files = sorted(p for p in folder.glob("*.py") if p.name != "__init__.py")
    packages = sorted(p for p in folder.iterdir() if p.is_dir() and (p / "__init__.py").is_file())
    for f in files:
        out.append(("  " * depth + f.name, summary(f)))
    for pkg in packages:
        out.append(("  " * depth + pkg.name + "/", summary(pkg / "__init__.py")))
        out.extend(_entries(pkg, depth + 1))
    return out


def tree(package: Path = PACKAGE) -> str:
    """The tree as the fenced block of docs/architecture.md.

    Parameters
    ----------
    package : pathlib.Path
        The package folder.

    Returns
    -------
    str
        The markdown: a fenced code block, one line per module and package.
    """
    entries = [("src/netfeat/", summary(package / "__init__.py"))] + _entries(package, 1)
    width = max(len(name) for name, _ in entries) + 2
    lines = [f"{name:<{width}}{text}".rstrip() for name, text in entries]
    return "```\n" + "\n".join(lines) + "\n```"


def block(text: str) -> str:
    """The generated part of docs/architecture.md's text, without the markers.

    Parameters
    ----------
    text : str
        The page.

    Returns
    -------
    str
        What lies between :data:`BEGIN` and :data:`END`, stripped.
    """
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[start:end].strip()


def rewrite(doc: Path = DOC) -> None:
    """Replace the generated block of ``doc`` with :func:`tree`.

    Parameters
    ----------
    doc : pathlib.Path
        docs/architecture.md.
    """
    text = doc.read_text()
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    doc.write_text(text[:start] + "\n" + tree() + "\n" + text[end:])


if __name__ == "__main__":
    rewrite(Path(sys.argv[1]) if len(sys.argv) > 1 else DOC)

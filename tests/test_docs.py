"""The documentation site builds with warnings as errors and no broken cross-reference."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

pytestmark = pytest.mark.skipif(importlib.util.find_spec("sphinx") is None,
                                reason="sphinx is not installed (the docs extra)")


@pytest.mark.slow
def test_site_builds_without_warnings(tmp_path):
    # -W: every warning fails; -n: every unresolved reference warns; -E: no saved environment.
    out = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-n", "-E", "-q", "-b", "html",
         "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    html = (tmp_path / "html" / "index.html").read_text()
    for page in ("casestudy", "formats", "scale", "decentralized", "nonlinear", "refusals", "paper-notes",
                 "benchmarks", "api"):
        assert f'href="{page}.html"' in html, page
    bench = (tmp_path / "html" / "benchmarks.html").read_text()
    assert "lazy greedy log det, 2,500 candidates, k = 100" in bench  # rendered from docs/benchmarks.json
    assert (tmp_path / "html" / "generated" / "netfeat.selection.html").exists()


@pytest.mark.slow
def test_broken_reference_fails_the_build(tmp_path):
    # The same configuration on a one-page site whose only reference points nowhere.
    src = tmp_path / "src"
    (src / "_ext").mkdir(parents=True)
    for ext in (DOCS / "_ext").glob("*.py"):
        (src / "_ext" / ext.name).write_text(ext.read_text())
    conf = (DOCS / "conf.py").read_text().replace('DOCS = Path(__file__).resolve().parent',
                                                   f'DOCS = Path({str(src)!r})')
    (src / "conf.py").write_text(conf)
    (src / "index.md").write_text("# Broken\n\nSee [a page that does not exist](nowhere.md).\n")
    out = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-n", "-E", "-q", "-b", "html", str(src), str(tmp_path / "html")],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert out.returncode != 0
    assert "nowhere" in out.stderr


def test_markdown_reader_translates_what_the_pages_use():
    """The bundled reader (used where MyST is not installed), on each construct the pages use."""
    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        from mdsubset import to_rst
    finally:
        sys.path.remove(str(DOCS / "_ext"))
    page = "\n".join([
        "# Title", "", "Text with `code`s, a [page](formats.md), an [API](api.rst), a [site](https://x.org),",
        "a |value| and name_ here.", "", "| a | b |", "|---|---|", "| `x \\| y` | 2 |", "",
        "* item one", "  continued", "  * nested", "* item two", "", "```toml", "k = 1", "```", "",
        "```{bench-table} b.json", ":commit: abc", "```", "", "<!-- hidden -->", "![alt](fig.png)",
    ])
    rst = to_rst(page).splitlines()
    assert rst[1:3] == ["Title", "====="]
    assert "Text with ``code``\\ s, a :doc:`page <formats>`, an :doc:`API <api>`, a `site <https://x.org>`__," in rst
    assert "a \\|value\\| and name\\_ here." in rst
    assert ".. list-table::" in rst and "   * - ``x | y``" in rst and "     - 2" in rst
    items = [line for line in rst if line.startswith(("* ", "  * "))]
    assert items == ["* item one", "  * nested", "* item two"]
    assert rst[rst.index("  * nested") - 1] == ""  # reST needs the blank line before a nested list
    assert ".. code-block:: toml" in rst and "   k = 1" in rst
    assert ".. bench-table:: b.json" in rst and "   :commit: abc" in rst
    assert not any("hidden" in line for line in rst)
    assert ".. image:: fig.png" in rst

"""The documentation site builds with warnings as errors and no broken cross-reference."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

pytestmark = [pytest.mark.docs, pytest.mark.slow,
              pytest.mark.skipif(importlib.util.find_spec("sphinx") is None or importlib.util.find_spec("myst_parser") is None,
                                 reason="sphinx or myst-parser is not installed (the docs extra)")]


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
    for page in ("usage", "results", "casestudy", "formats", "scale", "decentralized", "nonlinear", "refusals",
                 "paper-notes", "benchmarks", "development", "api"):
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


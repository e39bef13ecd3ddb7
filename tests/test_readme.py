"""The README is a front door that tells the truth: its two commands, its links, its headline lines.

The test command must be the one CI runs (``.ci/run``), every relative link must reach a file (and a
heading of it, for an anchor), and every headline line must link to its dated record under ``docs/``.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: The front door's size: evo's README is 8.7 kB, scikit-learn's 7.2 kB, GTSAM's 6.7 kB.  Reference
#: pages and measurement records go to docs/, not here.
MAX_BYTES = 8_000

_LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _slug(title: str) -> str:
    """GitHub's (and MyST's ``github_slugify``) anchor of a heading."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # a '#' in a code block is no heading
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*$", text, flags=re.M)}


def _section(text: str, title: str) -> str:
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end >= 0 else len(text)]


def _commands(text: str) -> list[str]:
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_the_two_commands_install_and_run_the_default_job_and_the_suite_as_ci_does():
    text = README.read_text()
    commands = _commands(text)
    assert commands[0] == "python3 -m venv .venv && . .venv/bin/activate && pip install . && netfeat run"
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.startswith(("#", "set ", "cd "))]
    assert ci == [commands[1]], (ci, commands[1])  # exactly the suite CI runs, from a fresh environment
    assert commands[1].endswith("&& python -m pytest")


def test_every_relative_link_reaches_a_file_and_its_heading():
    text = README.read_text()
    bad = []
    for target in _LINK.findall(text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        page = ROOT / path
        if not page.exists():
            bad.append(f"{target}: no such file")
        elif anchor and page.suffix == ".md" and anchor not in _anchors(page):
            bad.append(f"{target}: no heading with that anchor")
    assert not bad, bad


def test_the_link_check_can_fail():
    assert _slug("Measured 2026-12-22: the camera planner against the paper's (issue 28)") == \
        "measured-2026-12-22-the-camera-planner-against-the-papers-issue-28"
    assert "results" in _anchors(ROOT / "docs" / "vio.md")
    assert "no-such-heading" not in _anchors(ROOT / "docs" / "vio.md")


def test_every_headline_links_to_its_record_and_the_full_results():
    headlines = _section(README.read_text(), "Headline numbers")
    lines = re.split(r"\n\* ", headlines)[1:]
    assert len(lines) >= 5, headlines
    for line in lines:
        assert any(t.startswith("docs/") and t.partition("#")[0].endswith(".md") for t in _LINK.findall(line)), line
        assert re.search(r"\d", line), line  # a headline is a number
    assert "(docs/results.md)" in headlines


def test_the_readme_is_a_front_door():
    size = len(README.read_bytes())
    assert size <= MAX_BYTES, f"README.md is {size} bytes: move reference and records to docs/"
    text = README.read_text()
    for title in ("Install", "Quick start", "Headline numbers", "Documentation"):
        assert f"\n## {title}\n" in text, title

"""The ``bench-table`` directive: the targets table of a ``netfeat bench --json`` file.

Usage, in a page (MyST fence or reST directive)::

    .. bench-table:: benchmarks.json
       :command: netfeat bench --quick --json docs/benchmarks.json
       :commit: 3665c59
       :date: 2026-12-16
       :machine: a 2-core shared machine, loaded

The path is relative to the page. The table lists every target with its measured value, its limit
and its status, as the JSON holds them, and a line saying when, where and how it was measured.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import directives
from docutils.statemachine import StringList
from sphinx.util.docutils import SphinxDirective


def _shown(row: dict[str, Any]) -> str:
    value, unit = row.get("measured"), row.get("unit")
    if value is None:
        return "-"
    if unit == "x":
        return f"{value:.0f}x"
    if unit == "ratio":
        return f"{value:.2f}x"
    if unit == "B":
        return f"{value / 2**30:.2f} GiB"
    return f"{value * 1e3:.1f} ms" if value < 1 else f"{value:.2f} s"


def _limit(row: dict[str, Any]) -> str:
    limit, unit = row["limit"], row.get("unit")
    if unit == "x":
        return f">= {limit:.0f}x"
    if unit == "ratio":
        return f"<= {limit:g}x"
    if unit == "B":
        return f"<= {limit / 2**30:.0f} GiB"
    return f"<= {limit * 1e3:.0f} ms" if limit < 1 else f"<= {limit:g} s"


def table_lines(result: dict[str, Any]) -> list[str]:
    """reST lines of a list-table of ``result["targets"]``."""
    lines = [".. list-table::", "   :header-rows: 1", "", "   * - target", "     - measured", "     - limit",
             "     - status"]
    for row in result["targets"]:
        lines += [f"   * - {row['description']}", f"     - {_shown(row)}", f"     - {_limit(row)}",
                  f"     - {row['status']}"]
    return lines


class BenchTable(SphinxDirective):
    """Render the targets of a benchmark JSON file as a table, with its measurement record."""

    required_arguments = 1
    option_spec = {"command": directives.unchanged, "commit": directives.unchanged,
                   "date": directives.unchanged, "machine": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        rel, path = self.env.relfn2path(self.arguments[0])
        self.env.note_dependency(rel)
        try:
            result = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise self.error(f"bench-table: cannot read {rel}: {exc}") from None
        machine = result.get("machine", {})
        opts = self.options
        record = (f"Record ({opts.get('date', 'undated')}, commit {opts.get('commit', 'unknown')}, "
                  f"{opts.get('machine', 'machine not stated')}; {machine.get('cpus', '?')} CPUs, "
                  f"numpy {machine.get('numpy', '?')}; {'quick' if result.get('quick') else 'full'} run, "
                  f"seed {result.get('seed')}, {result.get('seconds', 0.0):.0f} s; "
                  f"{'all fast/naive checks passed' if result.get('ok') else 'A CHECK FAILED'}).")
        if "command" in opts:
            record += f" Command: ``{opts['command']}``."
        container = nodes.container()
        self.state.nested_parse(StringList([record, ""] + table_lines(result)), self.content_offset, container)
        return list(container.children)


def setup(app: Any) -> dict[str, Any]:
    app.add_directive("bench-table", BenchTable)
    return {"parallel_read_safe": True, "parallel_write_safe": True}

"""Let autosummary's signature column wrap between parameters.

``sphinx.ext.autosummary`` renders its tables with every space of the first column (the
signature) replaced by a no-break space, so a long signature cannot wrap and pushes the summary
column past the page's edge. This extension renders the table as it is, spaces kept; the
stylesheet (``_static/netfeat.css``) lets the column wrap. Listed after ``sphinx.ext.autosummary``.
"""

from __future__ import annotations

from typing import Any

from sphinx.ext.autosummary import autosummary_noop, autosummary_table


def _visit_keeping_spaces(self: Any, node: Any) -> None:
    """Render the table's rows as they are (autosummary's own visitor makes column 1 non-breaking)."""


def setup(app: Any) -> dict[str, Any]:
    app.add_node(autosummary_table, override=True, html=(_visit_keeping_spaces, autosummary_noop))
    return {"parallel_read_safe": True, "parallel_write_safe": True}

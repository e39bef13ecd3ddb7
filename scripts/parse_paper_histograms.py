"""Parse the leverage-score histograms of the paper's Fig. histogram_of_probability once.

The paper's LaTeX source draws the four panels (beta = 0, 1, 2, 5) with pgfplots
``\\addplot[ybar interval] table {x y ...}``: left bin edges ``x`` of width 0.001 on [0, 0.06] and the
frequency ``y`` of each bin (the frequencies of a panel sum to 1).  This script reads those tables
and writes ``src/netfeat/data/paper_histograms.json``, which netfeat ships so that its figures and
reports can draw and compare against the paper without the paper's source at run time.

Usage::

    python scripts/parse_paper_histograms.py ../shared/paper/scalable-networked-feature-selection.tex
"""

from __future__ import annotations

import hashlib
import json
import re
import sys
from pathlib import Path

import numpy as np

TABLE = re.compile(r"\\addplot\[ybar interval[^\]]*\]\s*table\[row sep=crcr\]\s*\{%\s*x\s+y\\\\([^}]*?)\};\s*"
                   r"\\addlegendentry\{\$\\beta\s*=\s*([0-9.]+)\s*\$\}", re.S)


def parse(tex: str) -> dict:
    panels = {}
    for body, beta in TABLE.findall(tex):
        rows = [r.split() for r in body.split("\\\\") if r.strip()]
        x = np.array([float(a) for a, _ in rows])
        y = np.array([float(b) for _, b in rows])
        # ybar interval: the last row closes the last bin, its y is not a bin.
        edges, freq = x, y[:-1]
        centres = (edges[:-1] + edges[1:]) / 2
        mean = float(np.sum(freq * centres) / freq.sum())
        std = float(np.sqrt(np.sum(freq * (centres - mean) ** 2) / freq.sum()))
        panels[f"{float(beta):g}"] = {
            "edges": [round(float(e), 6) for e in edges],
            "frequency": [float(f) for f in freq],
            "mean": round(mean, 6),
            "std": round(std, 6),
            "smallest_nonzero_frequency": float(freq[freq > 0].min()),
        }
    if sorted(panels) != ["0", "1", "2", "5"]:
        raise SystemExit(f"expected the four panels beta = 0, 1, 2, 5; found {sorted(panels)}")
    return panels


def main(argv: list[str]) -> None:
    src = Path(argv[1] if len(argv) > 1 else "../shared/paper/scalable-networked-feature-selection.tex")
    tex = src.read_text()
    out = {
        "source": "Fig. histogram_of_probability of 'Scalable Networked Feature Selection' (LaTeX source, "
                  "pgfplots ybar-interval tables); parsed by scripts/parse_paper_histograms.py",
        "source_sha256": hashlib.sha256(tex.encode()).hexdigest(),
        "quantity": "pi_f = r_f / n pooled over the steps of one run (2,499 scores per panel); bins of width "
                    "0.001 on [0, 0.06]; mean and std computed from the bin centres of the drawn bins (at beta = 5 "
                    "the frequencies sum to 2497/2499: two scores lie beyond 0.06 and are not in the table)",
        "by_beta": parse(tex),
    }
    dest = Path(__file__).resolve().parents[1] / "src" / "netfeat" / "data" / "paper_histograms.json"
    dest.write_text(json.dumps(out, indent=1) + "\n")
    for b, p in out["by_beta"].items():
        print(f"beta {b}: mean {p['mean']:.4f} std {p['std']:.4f} (1/{1 / p['smallest_nonzero_frequency']:.0f})")


if __name__ == "__main__":
    main(sys.argv)

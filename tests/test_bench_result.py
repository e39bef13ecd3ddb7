"""The benchmark's result object and its writers, without running the benchmark."""

from __future__ import annotations

import json

import numpy as np

from netfeat.bench.cli import BenchResult, print_summary, write_json, write_plot
from netfeat.bench.targets import TARGETS, targets_lines


def _result() -> BenchResult:
    targets = [{"target": "a@paper-2500", "description": TARGETS["a@paper-2500"][0], "measured": 0.0405,
                "limit": 0.050, "unit": "s", "status": "PASS"},
               {"target": "speedup/b", "description": TARGETS["speedup/b"][0], "measured": 27.0,
                "limit": 100.0, "unit": "x", "status": "MISS (0.27 of the target)"},
               {"target": "b@large", "description": TARGETS["b@large"][0], "measured": None,
                "limit": 10.0, "unit": "s", "status": "not run"}]
    return BenchResult(quick=True, seed=3, machine={"cpus": 2, "load_average": (float("nan"), 1.0, 1.0)},
                       scenes={"paper-62": {"n": 630, "m": np.int64(62)}}, sections={"naive": {"ok": True}},
                       targets=targets, rows=[{"op": "a", "median_s": np.float64(0.04)}], max_rss_bytes=2**30,
                       seconds=12.5, ok=True)


def test_json_keeps_the_key_order_and_plain_values(tmp_path):
    path = tmp_path / "bench.json"
    write_json(_result(), str(path))
    data = json.loads(path.read_text())
    assert list(data) == ["quick", "seed", "machine", "scenes", "naive", "targets", "max_rss_bytes", "rows",
                          "seconds", "ok"]
    assert data["machine"]["load_average"] == [None, 1.0, 1.0]  # NaN is written as null
    assert data["scenes"]["paper-62"]["m"] == 62 and data["rows"][0]["median_s"] == 0.04


def test_summary_prints_one_line_per_target_with_its_status(capsys):
    result = _result()
    print_summary(result)
    out = capsys.readouterr().out.splitlines()
    table = [line for line in out if line.startswith(("all H^f", "leverage scores vs", "all leverage scores, N"))]
    assert len(table) == 3
    assert table[0].split()[-1] == "PASS" and "40.5 ms" in table[0]
    assert table[1].endswith("MISS (0.27 of the target)") and " 27x " in table[1]
    assert table[2].endswith("not run")
    assert out[-1].endswith("benchmark took 12.5 s; all fast/naive checks passed")
    assert targets_lines(result.targets)[0].startswith("target")


def test_plot_is_written_only_when_the_size_scans_ran(tmp_path, capsys):
    path = tmp_path / "bench.png"
    write_plot(_result(), str(path))
    assert not path.exists() and capsys.readouterr().out == ""

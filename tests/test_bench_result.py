"""The benchmark's result object, its JSON and its printed text, without running the benchmark.

``tests/data/bench-quick.{json,txt}`` (``netfeat bench --quick --json``) and
``tests/data/bench-paper.{json,txt}`` (``netfeat bench --no-large --only paper,naive,casestudy --json``)
are what the benchmark wrote and printed before its text was made apart from its measuring: the
text made from the JSON alone must be that text, line for line.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from netfeat.bench.cli import print_summary, write_json, write_plot
from netfeat.bench.result import BenchResult, LargeRun, Machine, Row, SceneStats, TargetRow
from netfeat.bench.targets import TARGETS
from netfeat.bench.text import large_lines, result_lines, targets_lines

DATA = Path(__file__).resolve().parent / "data"


def _result() -> BenchResult:
    targets = [TargetRow("a@paper-2500", TARGETS["a@paper-2500"][0], 0.0405, 0.050, "s", "PASS"),
               TargetRow("speedup/b", TARGETS["speedup/b"][0], 27.0, 100.0, "x", "MISS (0.27 of the target)"),
               TargetRow("b@large", TARGETS["b@large"][0], None, 10.0, "s", "not run")]
    return BenchResult(quick=True, seed=3, machine=Machine(2, "Linux", "2.4", (float("nan"), 1.0, 1.0)),
                       scenes={"paper-62": SceneStats(630, int(np.int64(62)), 33.5, 96, 0.8, 23)},
                       targets=targets, rows=[Row("a", "paper-62", None, float(np.float64(0.04)), 0.03, 5, None)],
                       max_rss_bytes=2**30, seconds=12.5, ok=True)


def _recorded(name: str) -> tuple[dict, list[str]]:
    return json.loads((DATA / f"{name}.json").read_text()), (DATA / f"{name}.txt").read_text().splitlines()


def test_json_keeps_the_key_order_and_plain_values(tmp_path):
    path = tmp_path / "bench.json"
    write_json(_result(), str(path))
    data = json.loads(path.read_text())
    assert list(data) == ["quick", "seed", "machine", "scenes", "targets", "max_rss_bytes", "rows", "seconds", "ok"]
    assert data["machine"] == {"cpus": 2, "platform": "Linux", "numpy": "2.4", "load_average": [None, 1.0, 1.0]}
    assert data["scenes"]["paper-62"]["m"] == 62 and data["rows"][0]["median_s"] == 0.04
    assert "same_picks_as_greedy" not in data["rows"][0]  # written only on a lazy greedy row beside greedy


@pytest.mark.parametrize("name", ["bench-quick", "bench-paper"])
def test_json_round_trip_keeps_every_key_in_its_place(name, tmp_path):
    data, _ = _recorded(name)
    write_json(BenchResult.from_dict(data), str(tmp_path / "again.json"))
    again = json.loads((tmp_path / "again.json").read_text())
    assert json.dumps(again) == json.dumps(data)  # same keys, same order, same values
    assert BenchResult.from_dict(again) == BenchResult.from_dict(data)


def test_printed_text_is_the_recorded_text():
    """The text of a quick run, made from its JSON, is what the benchmark printed while it ran."""
    data, printed = _recorded("bench-quick")
    result = BenchResult.from_dict(data)
    result.machine.arch = "x86_64"  # printed, not written: the wall times too, from the recorded text
    assert result.casestudy is not None and result.estimators is not None
    for method, wall in zip(("leverage", "uniform", "greedy"), (0.2, 0.1, 1.1)):
        result.casestudy[method].wall_s = wall
    assert result.estimators.linear is not None and result.estimators.nonlinear is not None
    result.estimators.linear.wall_s, result.estimators.nonlinear.wall_s = 0.2, 0.3
    assert result_lines(result) == printed


def test_printed_text_of_the_full_paper_sections_is_the_recorded_text():
    """The full run's wide-camera reference and the naive greedy on 2,500 candidates ("D") print as recorded."""
    data, printed = _recorded("bench-paper")
    result = BenchResult.from_dict(data)
    result.machine.arch = "x86_64"
    assert result.casestudy is not None and result.naive is not None and "D" in result.naive.speedup
    for method, wall in zip(("leverage", "uniform", "greedy"), (0.7, 0.3, 4.3)):
        result.casestudy[method].wall_s = wall
    assert result_lines(result) == printed
    assert any(line.startswith("paper-2500-wide (reference") for line in printed)


def test_large_size_prints_its_memory_only_when_measured():
    result = _result()
    result.scenes["large-25000"] = SceneStats(6300, 25000, 28.0, 120, 250.0, 300)
    result.rows.append(Row("b", "large-25000", None, 2.5, 2.4, 3, 300 * 2**20))
    assert len(large_lines(result)) == 3 and "scene built" not in large_lines(result)[1]
    result.large = LargeRun(build_s=12.0, problem_bytes=700 * 2**20, memory_bytes=1000 * 2**20)
    lines = large_lines(result)
    assert lines[1].endswith("(scene built in 12.0 s)")
    assert lines[-1] == ("      leverage at the large size: 300 MiB allocated during the call + 700 MiB of problem data"
                         " = 0.98 GiB")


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

"""The benchmark: ``netfeat bench`` (:mod:`.cli`) and its parts.

* :mod:`.scenes`: the seeded scenes;
* :mod:`.naive`: the naive dense reference of the fast paths (also used by the tests);
* :mod:`.harness`: timing, memory, and the sections that run;
* :mod:`.result`: :class:`~.result.BenchResult`, the typed record of a run (its sections and rows), and
  its JSON object;
* :mod:`.text`: the printed text of a result (computes nothing);
* :mod:`.targets`: the speed and memory targets and their table;
* :mod:`.cli`: :func:`~.cli.compute_benchmark` (measures), :func:`~.cli.print_summary`,
  :func:`~.cli.write_json`, :func:`~.cli.write_plot`, :func:`run_benchmark` (all four) and the command line.
"""

from .cli import SECTIONS, compute_benchmark, main, run_benchmark
from .naive import CHECK_RTOL, naive_feature_information, naive_greedy, naive_leverage_scores
from .result import BenchResult
from .scenes import bench_scene
from .targets import TARGETS

__all__ = [
    "TARGETS", "CHECK_RTOL", "SECTIONS", "bench_scene", "naive_feature_information", "naive_leverage_scores",
    "naive_greedy", "BenchResult", "compute_benchmark", "run_benchmark", "main",
]

"""``netfeat stereo``: anticipatory feature selection on a real stereo stream (default: the shipped KITTI 00 frames).

* :mod:`.loop`: the per-frame plan (predicted poses, landmark estimates, predicted visibility, the
  frame's :class:`~netfeat.problem.Problem`), selection by any registry selector, and the closed
  loop with the stream estimator (:func:`~netfeat.streams.run_stream`);
* :mod:`.study`: every (method, budget, seed) run, scored against the ground truth (:func:`run_study`);
* :mod:`.summary`: the typed summary (:class:`StereoSummary`, ``netfeat-stereo-summary-v2``), computed before writing;
* :mod:`.markdown`: its tables; :mod:`.writer`: the output folder (writes only);
* :mod:`.cli`: the command.
"""

from ...streams.stereo import DEFAULT_METHODS, METHODS, StreamPlanner, StreamRun, run_stream
from .markdown import summary_markdown
from .study import ScoredRun, StereoStudy, run_study
from .summary import StereoSummary, summarize
from .writer import write_study

__all__ = ["METHODS", "DEFAULT_METHODS", "StreamPlanner", "StreamRun", "run_stream", "ScoredRun", "StereoStudy",
           "run_study", "StereoSummary", "summarize", "summary_markdown", "write_study"]

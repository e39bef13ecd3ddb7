"""``netfeat stereo``: anticipatory feature selection on a real stereo stream (default: the shipped KITTI 00 frames).

* the closed loop itself (the per-frame plan, selection by any registry selector, the stream estimator)
  is :mod:`netfeat.streams.stereo` (:func:`~netfeat.streams.stereo.run_stream`), which ``netfeat bench`` times too;
* :mod:`.study`: every (method, budget, seed) run, scored against the ground truth (:func:`run_study`);
* :mod:`.summary`: the typed summary (:class:`StereoSummary`, ``netfeat-stereo-summary-v2``), computed before writing;
* :mod:`.markdown`: its tables; :mod:`.writer`: the output folder (writes only);
* :mod:`.cli`: the command.
"""

from .markdown import summary_markdown
from .study import ScoredRun, StereoStudy, run_study
from .summary import StereoSummary, summarize
from .writer import write_study

__all__ = ["ScoredRun", "StereoStudy", "run_study", "StereoSummary", "summarize", "summary_markdown", "write_study"]

"""``netfeat stereo``: anticipatory feature selection on a real stereo stream (default: the shipped KITTI 00 frames).

* :mod:`.loop`: the per-frame plan (predicted poses, landmark estimates, predicted visibility, the
  frame's :class:`~netfeat.problem.Problem`), selection by any registry selector, and the closed
  loop with the stream estimator (:func:`run_stream`);
* :mod:`.study`: every (method, budget, seed) run, scored against the ground truth (:func:`run_study`);
* :mod:`.cli`: the command.
"""

from .loop import DEFAULT_METHODS, METHODS, StreamPlanner, StreamRun, run_stream
from .study import ScoredRun, StereoStudy, run_study, summarize

__all__ = ["METHODS", "DEFAULT_METHODS", "StreamPlanner", "StreamRun", "run_stream", "ScoredRun", "StereoStudy",
           "run_study", "summarize"]

"""The closed loops of the real streams: selection and a real estimator, frame by frame.

* :mod:`.stereo`: the stereo stream (KITTI): :class:`~.stereo.StreamPlanner` builds each frame's
  selection problem, :func:`~.stereo.run_stream` runs selection and the stream estimator over it;
* :mod:`.vio_planner` and :mod:`.vio`: the visual-inertial stream (EuRoC): :class:`~.vio_planner.VIOPlanner`
  and :func:`~.vio.run_vio`.

They read no ground truth; the studies (``netfeat stereo``, ``netfeat vio``, in :mod:`netfeat.experiments`) score
their runs, and ``netfeat bench`` times them (the benchmark never imports the experiments).
"""

from .stereo import StreamPlanner, StreamRun, run_stream
from .vio import VIORun, run_vio
from .vio_planner import VIOPlanner

__all__ = ["StreamPlanner", "StreamRun", "run_stream", "VIOPlanner", "VIORun", "run_vio"]

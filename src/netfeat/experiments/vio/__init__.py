"""``netfeat vio``: anticipatory feature selection on a real visual-inertial stream (EuRoC V1_01).

* the closed loop (:func:`netfeat.streams.vio.run_vio`) and its planner (:mod:`netfeat.streams.vio_planner`: each
  candidate's ``H^f`` over the IMU-predicted horizon, selected by the registry) live in :mod:`netfeat.streams`;
* :mod:`.study`: each run scored, and the study over methods, budgets and seeds;
* :mod:`.summary`: the typed summary (``netfeat-vio-summary-v1``) and its markdown;
* :mod:`.writer`: the output folder (summary.json, trajectories/ in TUM, vio_ate.png);
* :mod:`.cli`: the command.
"""

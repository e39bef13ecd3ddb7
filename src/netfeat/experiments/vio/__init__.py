"""``netfeat vio``: anticipatory feature selection on a real visual-inertial stream (EuRoC V1_01).

* :mod:`netfeat.streams.vio_planner`: each candidate's ``H^f`` over the IMU-predicted horizon, selected by the registry;
* :mod:`.study`: one closed-loop run (:func:`~netfeat.streams.vio.run_vio`) and the study over methods, budgets and seeds;
* :mod:`.summary`: the typed summary (``netfeat-vio-summary-v1``) and its markdown;
* :mod:`.writer`: the output folder (summary.json, trajectories/ in TUM, vio_ate.png);
* :mod:`.cli`: the command.
"""

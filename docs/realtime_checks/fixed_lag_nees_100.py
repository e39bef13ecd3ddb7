# Final NEES of one fixed-lag trial (lag 10), nonlinear world, paper size, 100 steps, leverage, seed 0.
# Usage: PYTHONPATH=src python docs/realtime_checks/fixed_lag_nees_100.py
import time

import numpy as np

from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation import simulate
from netfeat.stats import nees_interval

t0 = time.time()
r = simulate(PaperScenario(world="nonlinear", estimator="fixed-lag", method="leverage", seed=0, steps=100))
nees = np.asarray(r.nees)
dof = 30
print("final nees", nees[-1], "per dof", nees[-1] / dof, "mean over steps per dof", nees.mean() / dof,
      "band(1 run)", nees_interval(dof, 1), "wall", time.time() - t0)

"""``netfeat sweep``: Monte Carlo sweeps of the case study, resumable, local or on Dask.

* :mod:`.config`: sweep files (:class:`SweepConfig`, :func:`load_sweep`), trials and their ids;
* :mod:`.table`: the results table (:class:`ResultsTable`, SQLite);
* :mod:`.compute`: :func:`sweep` runs the pending trials into the table;
* :mod:`.claims`: the paired ratios per cell; :mod:`.report`: the table aggregated across seeds
  (:func:`sweep_report`, a :class:`SweepReport`); :mod:`.markdown`: its text; :mod:`.writer`: its folder
  (:func:`write_report`);
* :mod:`.cli`: the command.
"""

from .compute import SweepOutcome, sweep
from .config import SweepConfig, load_sweep
from .report import SweepReport, sweep_report
from .table import ResultsTable
from .writer import write_report

__all__ = ["sweep", "SweepOutcome", "SweepConfig", "load_sweep", "ResultsTable", "SweepReport", "sweep_report",
           "write_report"]

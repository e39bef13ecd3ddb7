"""Experiments: the paper's case study, its run folders and reports, and Monte Carlo sweeps.

Nothing here is loaded by ``import netfeat``.  Compute and write are separate steps:

* :mod:`.results`: the one reducer of trials, :class:`~.results.RunSummary` (the ``summary.json``
  schema) and :class:`~.results.CaseStudy`; the trials themselves come from :mod:`netfeat.simulation`
  (:func:`~netfeat.simulation.trial.simulate`);
* :mod:`.config`: run configs;
* :mod:`.run`: :func:`~.run.run_case_study` computes, :func:`~.run.write_run` writes;
  :mod:`.report` draws and writes the report of a computed run;
* :mod:`.executor`: the local process pool and Dask;
* :mod:`.sweep_config`, :mod:`.sweep_table`, :mod:`.sweep`, :mod:`.sweep_report`: sweeps.
"""

"""Experiments: one sub-package per study, each with its compute, typed summary, pure writer and markdown.

Nothing here is loaded by ``import netfeat``.  Compute and write are separate steps:

* :mod:`.casestudy`: the paper's case study (``netfeat run``): trials reduced to
  :class:`~.casestudy.results.RunSummary` (the ``summary.json`` schema) and
  :class:`~.casestudy.results.CaseStudy`, its claims, the worlds and the decentralized figures, the run
  folder and its report; the trials themselves come from :mod:`netfeat.simulation`;
* :mod:`.sweep`: Monte Carlo sweeps (``netfeat sweep``): configs, the results table, the runs, the report;
* :mod:`.stereo` and :mod:`.vio`: the real-stream studies (``netfeat stereo``, ``netfeat vio``);
* :mod:`.executor`: the local process pool and Dask, shared by the studies;
* :mod:`.configfile`: their TOML files, read with one-line errors.
"""

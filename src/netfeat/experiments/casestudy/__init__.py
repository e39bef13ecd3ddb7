"""``netfeat run``: the paper's case study, computed, then written.

* :mod:`.config`: run configs (:class:`RunConfig`, :func:`load_config`) and their TOML;
* :mod:`.results`: the one reducer of trials, :class:`RunSummary` (the ``summary.json`` schema) and
  :class:`CaseStudy`;
* :mod:`.claims`, :mod:`.verdicts`: the paper's claims as typed verdicts;
* :mod:`.nonlinear`: the claims per world and estimator (``run.worlds``);
* :mod:`.decentralized`: the figures of merit of decentralized selection;
* :mod:`.run`: :func:`run_case_study` computes, :func:`write_run` writes;
  :mod:`.report` draws and writes the report of a computed run;
* :mod:`.cli`: ``netfeat run`` and ``netfeat problem export``.
"""

from .config import RunConfig, load_config
from .results import CaseStudy, RunSummary
from .run import run_case_study, write_run

__all__ = ["RunConfig", "load_config", "CaseStudy", "RunSummary", "run_case_study", "write_run"]

"""The paper's claims re-checked in the nonlinear world and with iSAM2.

Two pieces for the run report, ``summary.json`` and ``netfeat bench``:

* :func:`nonlinear_claims` (pure): from the :class:`~netfeat.simulation.results.TrialResult`
  list of one or more runs, per ``(world, estimator)``: leverage and greedy against uniform on
  theta and psi (paired by seed, 95% t intervals of the difference), covariance against beta,
  and consistency as ANEES with its chi-square interval (how optimistic the estimator is);
* its markdown (the worlds and estimators side by side for the same seeds) is
  :func:`~netfeat.experiments.casestudy.markdown.worlds_markdown`;

``python -m netfeat.experiments.casestudy.nonlinear --seeds 3 --json out.json`` runs every
``(world, estimator)`` combination and prints the section.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any, Iterable

import numpy as np

from ...scenarios.paper import PaperScenario
from ...simulation.results import TrialResult
from ...stats import LEVEL as STATS_LEVEL, mean_interval, nees_interval
from .results import per_seed
from .verdicts import Anees, CovarianceVsBeta, MethodMeans, VsUniform, WorldClaims

__all__ = ["nonlinear_claims", "run_combinations"]

#: Two-sided level of every interval in this section (that of :mod:`netfeat.stats`).
LEVEL = STATS_LEVEL


def _label(sc: PaperScenario) -> str:
    return f"{sc.world}/{sc.estimator}"


def nonlinear_claims(results: Iterable[TrialResult], beta: float | None = None,
                     connectivity_method: str = "leverage") -> dict[str, WorldClaims]:
    """The claims per ``"world/estimator"`` (see module docstring).

    Parameters
    ----------
    results : iterable of TrialResult
        Trials of any mix of worlds and estimators; the methods are compared at ``beta``.
    beta : float, optional
        Comparison beta (default: the beta of the first trial, which is the run's
        ``scenario.beta``).
    connectivity_method : str
        The method whose trials at several betas test "covariance against beta".

    Returns
    -------
    dict of str to WorldClaims
        ``{label: WorldClaims}`` (:mod:`netfeat.experiments.casestudy.verdicts`; as JSON ``{"methods": {m:
        {"mean_theta", "mean_psi", "seeds"}}, "vs_uniform": {m: {"theta": {...}, "psi": {...}}},
        "covariance_vs_beta": {...}, "anees": {...}}``).  ``vs_uniform[m][q]`` has the per-seed paired difference
        ``m - uniform`` (``mean``, ``ci_95``), the ratio of the means and the verdicts
        ``beats_uniform`` (mean difference < 0) and ``beats_uniform_95`` (the whole interval
        below 0).  ``anees`` pools the final-step NEES of every trial (independent runs):
        ``final`` (their mean) against ``interval_95`` (chi2(R dof) / R), ``consistent``, their
        median ``final_median`` beside it (a consistent run's median NEES is chi2(dof)'s, about
        dof - 2/3), the optimism ``final_over_dof``, ``final_median_over_dof`` and
        ``mean_over_dof`` (NEES / dof averaged over runs and steps 1..T; 1 for a consistent
        estimator, above 1 when its covariance is too small), and ``runs_above_97_5``: how many
        runs lie above a single run's 97.5% chi-square quantile (the outliers).
    """
    results = list(results)
    if not results:
        return {}
    beta0 = float(results[0].scenario.beta if beta is None else beta)
    out: dict[str, WorldClaims] = {}
    for label in sorted({_label(r.scenario) for r in results}):
        rs = [r for r in results if _label(r.scenario) == label]
        at = [r for r in rs if float(r.scenario.beta) == beta0]
        order = list(dict.fromkeys(r.scenario.method for r in at))  # methods in trial order
        values = {m: per_seed([r for r in at if r.scenario.method == m]) for m in order}
        methods = {m: MethodMeans(float(np.mean(v["mean_theta"])), float(np.mean(v["mean_psi"])), v["seeds"])
                   for m, v in values.items()}
        vs = _vs_uniform(values)
        conn: dict[float, list[float]] = {}
        for r in rs:
            if r.scenario.method == connectivity_method:
                conn.setdefault(float(r.scenario.beta), []).append(float(r.spectral[1:].mean()))
        betas = sorted(conn)
        spec = [float(np.mean(conn[b])) for b in betas]
        final = np.array([r.nees[-1] for r in rs])
        dof = 3 * rs[0].scenario.robots
        out[label] = WorldClaims(world=rs[0].scenario.world, estimator=rs[0].scenario.estimator,
                                 sigma_angle=float(rs[0].scenario.sigma_angle), comparison_beta=beta0,
                                 methods=methods, vs_uniform=vs,
                                 covariance_vs_beta=CovarianceVsBeta(connectivity_method, betas, spec),
                                 anees=_anees(final, dof, [r.nees for r in rs]))
    return out


def _vs_uniform(values: dict[str, dict[str, list]]) -> dict[str, dict[str, VsUniform]]:
    """Each method against uniform on its paired seeds: ``{m: {"theta": VsUniform, "psi": VsUniform}}``.

    ``values``: each method's :func:`~netfeat.experiments.casestudy.results.per_seed`.
    """
    vs: dict[str, dict[str, VsUniform]] = {}
    if "uniform" not in values:
        return vs
    U = values["uniform"]
    iu = {s: k for k, s in enumerate(U["seeds"])}
    for m in (m for m in values if m != "uniform"):
        im = {s: k for k, s in enumerate(values[m]["seeds"])}
        seeds = sorted(set(im) & set(iu))
        if not seeds:
            continue
        row = {}
        for name in ("theta", "psi"):
            a = np.array([values[m][f"mean_{name}"][im[s]] for s in seeds])
            b = np.array([U[f"mean_{name}"][iu[s]] for s in seeds])
            iv = mean_interval((a - b).tolist(), LEVEL)  # the per-seed paired difference m - uniform
            ci = iv.json_interval()
            row[name] = VsUniform(iv.mean, None if ci is None else (ci[0], ci[1]), iv.n, float(a.mean() / b.mean()),
                                  None if ci is None else float(iv.sd))
        vs[m] = row
    return vs


def _anees(final: np.ndarray, dof: int, nees: list[np.ndarray]) -> Anees:
    """The pooled final-step NEES of independent runs against its chi-square interval."""
    lo, hi = nees_interval(dof, len(final), LEVEL)
    return Anees(runs=int(len(final)), dof=dof, final=float(final.mean()), interval_95=(lo, hi),
                 consistent=bool(lo <= final.mean() <= hi), final_over_dof=float(final.mean() / dof),
                 mean_over_dof=float(np.mean([x[1:].mean() for x in nees]) / dof),
                 final_median=float(np.median(final)), final_median_over_dof=float(np.median(final) / dof),
                 runs_above_97_5=int(np.sum(final > nees_interval(dof, 1, LEVEL)[1])))  # one run's band


def run_combinations(base: PaperScenario, seeds: int, methods=("leverage", "greedy", "uniform"),
                     combos=(("linear", "filter"), ("nonlinear", "filter"), ("nonlinear", "isam2")),
                     betas: tuple[float, ...] = (), workers: int = 1) -> list[TrialResult]:
    """Every method x seed (and the leverage trials at ``betas``) for each ``(world, estimator)``, in
    ``workers`` processes (:func:`~netfeat.experiments.executor.run_all`)."""
    from ...simulation.trial import simulate
    from ..executor import run_all

    trials = []
    for w, e in combos:
        for s in range(seeds):
            for m in methods:
                trials.append(base.replace(world=w, estimator=e, method=m, seed=base.seed + s))
            for b in betas:
                if float(b) != float(base.beta):
                    trials.append(base.replace(world=w, estimator=e, method="leverage", beta=float(b), seed=base.seed + s))
    return run_all(simulate, trials, workers)


def _main(argv: list[str] | None = None) -> None:  # pragma: no cover - a measurement script
    p = argparse.ArgumentParser(prog="python -m netfeat.experiments.casestudy.nonlinear")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--betas", type=float, nargs="*", default=[])
    p.add_argument("--methods", nargs="*", default=["leverage", "greedy", "uniform"])
    p.add_argument("--combos", nargs="*", default=["linear/filter", "nonlinear/filter", "nonlinear/isam2"])
    p.add_argument("--set", nargs="*", default=[], help="scenario overrides key=value (numbers as floats/ints)")
    p.add_argument("--json", default=None)
    p.add_argument("--time", action="store_true", help="also time_estimators at this size")
    a = p.parse_args(argv)
    kw: dict[str, Any] = {}
    for item in a.set:
        k, v = item.split("=", 1)
        kw[k] = int(v) if v.lstrip("-").isdigit() else (float(v) if v.replace(".", "", 1).replace("e-", "", 1).isdigit() else v)
    base = PaperScenario(**kw)
    t0 = time.perf_counter()
    combos = [tuple(c.split("/")) for c in a.combos]
    res = run_combinations(base, a.seeds, methods=tuple(a.methods), combos=combos, betas=tuple(a.betas), workers=a.workers)
    claims = nonlinear_claims(res, beta=base.beta)
    from .markdown import worlds_markdown

    print("\n".join(worlds_markdown(claims)))
    out = {"claims": {k: v.to_dict() for k, v in claims.items()}, "elapsed_seconds": time.perf_counter() - t0, "scenario": base.to_dict()}
    if a.time:
        from ...simulation.timing import time_estimators

        out["time_estimators"] = {w: time_estimators(**{**kw, "world": w}) for w in ("linear", "nonlinear")}
        print(json.dumps(out["time_estimators"], indent=2))
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=2, sort_keys=True)


if __name__ == "__main__":  # pragma: no cover
    _main()

"""Figures of merit of decentralized leverage selection, as pure functions.

* :func:`score_errors`: median relative error of the robots' local scores against the central
  ones, per ``hops``, on planning problems of the case study with a finite ``comm_range``;
* :func:`team_accuracy`: mean theta and psi per method over seeds, with 95% confidence intervals;
* :func:`paired_ratios`: theta and psi of decentralized-leverage per ``hops`` as paired ratios to
  central leverage and to uniform (per-seed ratio, Student-t 95% interval), with bytes and rounds;
* :func:`message_costs`: bytes per robot per step against N on ``netfeat problem random`` scenes;
* :func:`report_figures_of_merit`: the small figures of merit a run computes for its report (its
  markdown is :func:`~netfeat.experiments.casestudy.markdown.decentral_markdown` and :func:`~netfeat.experiments.casestudy.markdown.decentral_section`).

``python -m netfeat.experiments.casestudy.decentralized --out DIR`` runs all of them and writes
``DIR/decentral.json`` and the figure ``DIR/decentral.png`` (:mod:`netfeat.plotting.decentralized`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Sequence

import numpy as np

from ..._aggregate import messages_summary
from ...problem import Problem
from ...scenarios.paper import PaperScenario
from ...scores import leverage_scores
from ...selection.decentralized import central_message_cost, knowledge_from_problem, run_team
from ...stats import Interval, mean_interval, paired_ratio
from .merit import DecentralFigures, MessageCosts, ScoreErrors

__all__ = ["score_errors", "local_score_errors", "team_accuracy", "paired_ratios", "message_costs",
           "report_figures_of_merit", "DEFAULT_COMM_RANGE"]

#: The communication range of the figures of merit.  The paper's robots fly 1 apart in p (and up to
#: about 2 apart in z): at d = 2.5 a link's weight is exp(-2.5) = 0.08 of a unit link (beta = 1), so the
#: links cut away carry little information, yet each robot hears only its 2 to 4 nearest team mates
#: and the link graph of N = 10 has a diameter of about 5: hops = 2 is a real neighbourhood.
DEFAULT_COMM_RANGE = 2.5


def _problems(sc: PaperScenario, times: Sequence[int]):
    """Planning problems of one trial (driven by ``sc.method``) at the given steps."""
    from ..._linalg import blas_threads
    from ...simulation.loop import TrialLoop

    out = []
    with blas_threads(1):
        loop = TrialLoop(sc)
        for t in sorted(times):
            loop.run_to(t)
            out.append(loop.plan(validate=False))
    return out


def score_errors(scenario: PaperScenario, seeds: Sequence[int], times: Sequence[int],
                 hops: Sequence[int] = (1, 2, 3), rounds: int | None = None, outside: str = "condition") -> ScoreErrors:
    """Median relative error ``|r_f^loc - r_f| / r_f`` of the local scores, per hops.

    The problems are those the case study plans at ``times`` of each seed's trial (driven by
    ``scenario.method``).  Returns a :class:`~.merit.ScoreErrors` (``hops``, ``median``, ``p90``, ``median_t``,
    ``problems``, ``rounds``, ``outside``); ``median_t`` is the error of the neighbourhood term ``t_f`` alone (with
    the exact shared term, :func:`local_score_errors`), separating truncation from consensus error.
    """
    problems = [p for seed in seeds for p in _problems(scenario.replace(seed=int(seed)), times)]
    return problem_score_errors(problems, hops, rounds, outside)


def problem_score_errors(problems: Sequence[Problem], hops: Sequence[int] = (1, 2, 3), rounds: int | None = None,
                         outside: str = "condition") -> ScoreErrors:
    """:func:`score_errors` on given planning problems (those without candidates are skipped)."""
    errs: dict[int, list] = {h: [] for h in hops}
    errs_t: dict[int, list] = {h: [] for h in hops}
    count = 0
    for p in problems:
        if p.m == 0:
            continue
        count += 1
        r = leverage_scores(p).r
        kn = knowledge_from_problem(p)
        for h in hops:
            e, e_t = local_score_errors(p, r, kn, h, rounds, outside)
            errs[h].append(e)
            errs_t[h].append(e_t)
    return ScoreErrors(
        hops=[int(h) for h in hops],
        median=[float(np.median(np.concatenate(errs[h]))) for h in hops],
        p90=[float(np.quantile(np.concatenate(errs[h]), 0.9)) for h in hops],
        median_t=[float(np.median(np.concatenate(errs_t[h]))) for h in hops],
        problems=count, rounds=None if rounds is None else int(rounds), outside=outside,
    )


def local_score_errors(problem, r: np.ndarray, knowledge, hops: int, rounds: int | None = None,
                       outside: str = "condition") -> tuple[np.ndarray, np.ndarray]:
    """Relative errors ``|r_f^loc - r_f| / r_f`` of the robots' scores, and of their ``t_f`` with the
    exact shared term, on one problem (``r``: its central leverage scores, (m,)).

    The exact shared term is ``Tr(Sigma H_tilde) p_f / sum_g p_g`` with ``Tr(Sigma H_tilde) = n -
    sum_g t_g`` from the local ``t``: the share :func:`~netfeat.scores.leverage_scores` and the
    robots give each candidate (eq. lever_score; ``1 / m`` of it without survival probabilities).
    Returns two (m,) float arrays.
    """
    team = run_team(knowledge, problem.m, 1, hops=hops, rounds=rounds, outside=outside, rng=0)
    pw = problem.features.weights
    shared = (problem.n - team.t.sum()) * pw / pw.sum() if pw.sum() > 0 else np.zeros(problem.m)
    return np.abs(team.scores - r) / r, np.abs(shared + team.t - r) / r


def _trial(sc: PaperScenario) -> dict[str, Any]:
    from ...simulation.trial import simulate

    res = simulate(sc)
    return {"method": sc.method, "seed": sc.seed, "mean_theta": float(np.mean(res.theta)),
            "mean_psi": float(np.mean(res.psi)), "final_theta": float(res.theta[-1]),
            "selected_per_step": float(np.mean([len(s) for s in res.selected])),
            "messages": messages_summary(res.messages)}


def team_accuracy(scenario: PaperScenario, methods: Sequence[str], seeds: Sequence[int],
                  workers: int = 1) -> dict[str, Any]:
    """Mean theta and psi (time-averaged per trial) per method with 95% CIs over seeds.

    Returns ``{method: {"mean_theta": ci, "mean_psi": ci, "final_theta": ci, "selected_per_step": mean,
    "messages": {...} or None, "trials": [...]}}`` with ``ci`` a :class:`netfeat.stats.Interval`
    (:func:`~netfeat.stats.mean_interval`).
    """
    from ..executor import run_all

    rows = run_all(_trial, [scenario.replace(method=m, seed=int(s)) for m in methods for s in seeds], workers)
    out: dict[str, Any] = {}
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        msgs = [r["messages"] for r in mine if r["messages"]]
        out[m] = {
            "mean_theta": mean_interval([r["mean_theta"] for r in mine]),
            "mean_psi": mean_interval([r["mean_psi"] for r in mine]),
            "final_theta": mean_interval([r["final_theta"] for r in mine]),
            "selected_per_step": float(np.mean([r["selected_per_step"] for r in mine])),
            "messages": ({k: float(np.mean([x[k] for x in msgs])) for k in msgs[0]} if msgs else None),
            "trials": mine,
        }
    return out


def paired_ratios(scenario: PaperScenario, seeds: Sequence[int], hops: Sequence[int] = (1, 2, 3),
                  baselines: Sequence[str] = ("leverage", "uniform"), known: Sequence[dict] = ()) -> dict[str, Any]:
    """Paired ratios of decentralized-leverage to each baseline, per ``hops``.

    Every trial of a seed sees the same landmarks and noise streams, so the ratio of the time-averaged
    theta (and psi) is taken per seed and summarised by :func:`netfeat.stats.paired_ratio`
    (mean and Student-t 95% interval).  ``known``: trials already run (rows of an earlier call's
    ``"trials"``, same scenario) that are reused instead of run again.  Returns ``{"trials": [...], "ratios": {"h=<h>": {baseline:
    {"theta": Interval, "psi": Interval}}}, "messages": {"h=<h>": {...}}, "seeds": [...]}`` (as JSON each
    :class:`~netfeat.stats.Interval` in the one shape ``{"n", "mean", "sd", "low", "high"}``).
    """
    have = {(r["method"], r.get("hops"), r["seed"]): r for r in known}
    plan: list[tuple[str, int | None, int]] = [(m, None, int(s)) for s in seeds for m in baselines]
    plan += [("decentralized-leverage", int(h), int(s)) for h in hops for s in seeds]
    rows = []
    for m, h, s in plan:
        if (m, h, s) not in have:
            sc = scenario.replace(method=m, seed=s, **({} if h is None else {"hops": h}))
            have[(m, h, s)] = {**_trial(sc), "hops": h}
        rows.append(have[(m, h, s)])
    out: dict[str, Any] = {"trials": rows, "ratios": {}, "messages": {}, "seeds": [int(s) for s in seeds]}

    def per_seed(method: str, key: str, h: int | None = None) -> np.ndarray:
        got = {r["seed"]: r[key] for r in rows if r["method"] == method and r.get("hops") == h}
        return np.array([got[int(s)] for s in seeds])

    for h in hops:
        name = f"h={int(h)}"
        out["ratios"][name] = {
            b: {q: paired_ratio(per_seed("decentralized-leverage", f"mean_{q}", int(h)), per_seed(b, f"mean_{q}"))
                for q in ("theta", "psi")}
            for b in baselines}
        msgs = [r["messages"] for r in rows if r.get("hops") == int(h) and r["messages"]]
        summary = {k: float(np.mean([x[k] for x in msgs])) for k in msgs[0]} if msgs else {}
        summary["selected_per_step"] = float(np.mean([r["selected_per_step"] for r in rows if r.get("hops") == int(h)]))
        out["messages"][name] = summary
    return out


def message_costs(robots: Sequence[int] = (10, 30, 100), horizon: int = 10, seeds: Sequence[int] = (0, 1, 2),
                  comm_range: float = DEFAULT_COMM_RANGE, hops: int = 2, rounds: int | None = None, budget: int = 10,
                  landmarks_per_robot: float = 20.0) -> MessageCosts:
    """Bytes per robot per step of decentralized-leverage and of the central method against N.

    Scenes are ``netfeat problem random --robots N --horizon M --comm-range R`` with
    ``landmarks_per_robot * N`` landmarks (the scene's box grows with the line of robots, so this
    keeps the candidates per robot about constant).  Returns a :class:`~.merit.MessageCosts` (means
    over seeds).
    """
    from ...scenarios import random_problem

    rows: dict[str, list] = {k: [] for k in ("decentralized", "central", "centre_in", "candidates_per_robot", "degree", "messages")}
    for N in robots:
        acc: dict[str, list] = {k: [] for k in rows}
        for seed in seeds:
            p = random_problem(robots=int(N), horizon=horizon, landmarks=int(round(landmarks_per_robot * N)),
                               rng=int(seed), comm_range=comm_range)
            kn = knowledge_from_problem(p)
            team = run_team(kn, p.m, min(budget, p.m), hops=hops, rounds=rounds, rng=0)
            c = central_message_cost(kn, min(budget, p.m))
            acc["decentralized"].append(team.messages()["bytes_per_robot"])
            acc["messages"].append(team.messages()["messages_per_robot"])
            acc["central"].append(c["bytes_per_robot"])
            acc["centre_in"].append(c["centre_bytes_in"])
            acc["candidates_per_robot"].append(p.m / N)
            acc["degree"].append(float(np.mean([len(k.neighbours) for k in kn])))
        for k in rows:
            rows[k].append(float(np.mean(acc[k])))
    return MessageCosts(robots=[int(n) for n in robots], horizon=horizon, comm_range=comm_range, hops=hops, **rows)


def report_figures_of_merit(scenario: PaperScenario, robots: Sequence[int] = (4, 8, 16),
                            problems: Sequence[Problem] | None = None) -> DecentralFigures:
    """The figures of merit of the run report's decentralized section (``errors``, ``costs``).

    Kept small so the run stays fast: the score errors (:func:`score_errors`) on two planning
    problems of the run's scenario (its first seed's leverage trial, steps 0 and T/2, hops 1, 2, 3)
    and the bytes per robot (:func:`message_costs`) on one ``netfeat problem random`` scene per N in
    ``robots`` (horizon min(M, 5), the run's ``comm_range`` and ``hops``).  ``problems``: those two
    problems when the run already has them (its scene snapshot), so that no trial is run again.
    """
    if problems is None:
        errors = score_errors(scenario.replace(method="leverage"), [scenario.seed], [0, scenario.steps // 2])
    else:
        errors = problem_score_errors(problems)
    costs = message_costs(robots=robots, horizon=min(scenario.horizon, 5), seeds=(0,),
                          comm_range=scenario.comm_range, hops=scenario.hops)
    return DecentralFigures(errors, costs)





def _json_value(v: Any) -> Any:
    """decentral.json's values: an accuracy interval in the one shape ``{"n", "mean", "sd", "low", "high"}``
    (:meth:`netfeat.stats.Interval.to_json`; files written before spelled it ``{"mean", "lo", "hi", "n"}``),
    the figures of merit as their records' objects, numpy numbers as floats."""
    if isinstance(v, (Interval, ScoreErrors, MessageCosts)):
        return v.to_dict() if not isinstance(v, Interval) else v.to_json()
    return float(v)


def _main(argv: Sequence[str] | None = None) -> int:  # pragma: no cover - thin wrapper, run by hand
    import argparse
    import json
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m netfeat.experiments.casestudy.decentralized")
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--comm-range", type=float, default=DEFAULT_COMM_RANGE)
    ap.add_argument("--skip", default="", help="comma list of parts to skip: errors,accuracy,costs")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    skip = set(filter(None, a.skip.split(",")))
    sc = PaperScenario(steps=a.steps, horizon=a.horizon, comm_range=a.comm_range)
    result: dict[str, Any] = {"scenario": dataclasses.asdict(sc)}
    seeds = list(range(a.seeds))
    if "costs" not in skip:
        result["costs"] = message_costs(comm_range=a.comm_range)
        print(json.dumps(result["costs"].to_dict()), flush=True)
    if "errors" not in skip:
        times = list(range(0, a.steps, max(1, a.steps // 4)))
        result["errors"] = score_errors(sc.replace(method="leverage"), seeds, times)
        print(json.dumps(result["errors"].to_dict()), flush=True)
    if "accuracy" not in skip:
        result["accuracy"] = team_accuracy(sc, ["decentralized-leverage", "leverage", "greedy", "uniform"], seeds, a.workers)
    from .markdown import decentral_markdown

    (out / "decentral.json").write_text(json.dumps(result, indent=1, default=_json_value))
    (out / "decentral.md").write_text("\n".join(decentral_markdown(result.get("errors"), result.get("accuracy"), result.get("costs"))))
    if "errors" in result and "costs" in result:
        from ...plotting.decentralized import decentral_figure

        decentral_figure(result["errors"], result["costs"]).savefig(out / "decentral.png", dpi=120)
    print("\n".join(decentral_markdown(result.get("errors"), result.get("accuracy"), result.get("costs"))))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(_main())

"""The case study's markdown: ``report.md``'s text from a computed run, and its sections.

Pure text from typed results (nothing here computes, draws or writes): the numbers and the paper's
claims (:func:`report_markdown`), the worlds and estimators side by side (:func:`worlds_markdown`),
the decentralized figures of merit (:func:`decentral_markdown`, :func:`decentral_section`).
:mod:`~netfeat.experiments.casestudy.report` writes them with the figures.
"""

from __future__ import annotations

from ...scenarios.paper import PaperScenario
from .config import RunConfig
from .merit import DecentralFigures, MessageCosts, ScoreErrors
from .results import RunSummary
from .timing import RunTiming
from .verdicts import ConnectivityClaim, CorollaryClaim, HistogramClaim, PairedRatio, VsUniform, WorldClaims, increasing

__all__ = ["FIGURES", "report_markdown", "worlds_markdown", "decentral_markdown", "decentral_section"]

#: Figure file stem -> the paper's figure it reproduces.
FIGURES = {
    "estimation_error": "Fig. estimation_error (localization error per method)",
    "covariance_ratio": "Fig. covariance ratio (psi per method)",
    "connectivity_covariance": "Fig. network_connectivity_vs covariance (spectral measure per beta)",
    "histogram_pi": "Fig. histogram_of_probability (pi_f = r_f / n per beta)",
    "selection_time": "selection time per step (the paper's complexity argument)",
}


def _verdict(ok: bool) -> str:
    return "**supported**" if ok else "**not supported**"


def _iv(c: PairedRatio) -> str:
    iv = c.interval_95
    return "no interval (one seed)" if iv is None else f"[{iv[0]:.3f}, {iv[1]:.3f}]"


def _paired_claims(pr: dict[str, dict[str, PairedRatio]]) -> list[str]:
    """The method comparisons, with verdicts from the paired intervals only (``claims.paired_ratios``)."""
    names = {"mean_theta": "mean theta", "mean_psi": "mean psi"}
    lines = ["| ratio (per seed, then averaged) | metric | ratio | 95% interval | seeds | verdict |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {pair} | {names[m]} | {c.ratio:.3f} | {_iv(c)} | {c.seeds} | {c.verdict} |"
              for pair, row in pr.items() for m, c in row.items()]

    def say(pair: str, metric: str) -> str:
        c = pr[pair][metric]
        return f"{pair} = {c.ratio:.3f} {_iv(c)}: **{c.verdict}**"

    out = ["A ratio below 1 means the first method's error is lower. A comparison is *supported* when its paired "
           "95% interval lies below 1, *contradicted* when it lies above 1, and *not shown* otherwise; the seeds are "
           "paired (common random numbers: both methods see the same landmarks and the same noise on the same "
           "measurement), so the interval is that of the per-seed ratio.", "", *lines, ""]
    for metric, claim in (("mean_theta", "**Leverage sampling and greedy both beat uniform sampling on localization "
                                         "error, leverage coming close to greedy (Fig. estimation_error).**"),
                          ("mean_psi", "**The same holds for the covariance ratio psi (Fig. covariance ratio).**")):
        parts = [say(p, metric) for p in ("leverage/uniform", "greedy/uniform", "leverage/greedy") if p in pr]
        out += [f"{claim} " + "; ".join(parts) + ".", ""]
    out += ["psi is the largest eigenvalue of the covariance, which lies along the team's common translation: "
            "features and links are blind to a common shift of the team (the null space of every H^f and of the "
            "Laplacian), so selection acts on psi only by slowing that drift (features tracked from step to step work "
            "as visual odometry; the tracks' mean length is in the table above).", ""]
    return out


def _nees_flags(summary: RunSummary) -> list[str]:
    """One line per group whose final ANEES lies outside its chi-square 95% interval."""
    groups = [(f"{m} (beta = {summary.comparison_beta:g})", g) for m, g in summary.by_method.items()]
    groups += [(f"{summary.connectivity_method} at beta = {b}", g) for b, g in summary.by_beta.items()]
    out = []
    for name, g in groups:
        lo, hi = g.nees.interval_95
        if not lo <= g.nees.final <= hi:
            side = "below (the filter is pessimistic there)" if g.nees.final < lo else "above (the filter is optimistic there)"
            out.append(f"- **{name}**: final ANEES {g.nees.final:.2f} lies {side} its 95% interval "
                       f"({lo:.2f}, {hi:.2f}) over {len(g.seeds)} runs.")
    if not out:
        return ["Every group's final ANEES lies inside its own chi-square 95% interval.", ""]
    return ["**Groups whose NEES lies outside its chi-square 95% interval** (one group in twenty does by chance "
            "when the filter is consistent):", "", *out, ""]


def _histogram_claim(hs: HistogramClaim, betas: list[str]) -> list[str]:
    """Theorem 3's histogram claim: direction (std grows with beta) and magnitude (against the paper's stds)."""
    stds = hs.std
    ratio = stds[-1] / stds[0] if stds[0] > 0 else float("nan")
    word = {"supported in direction and magnitude": "**supported** in direction and magnitude",
            "supported in direction only": "**supported in direction only**"}.get(hs.verdict, f"**{hs.verdict}**")
    table: list[str] = []
    detail = f": the largest beta's std is {ratio:.2f} times the smallest's."
    if hs.paper is not None:
        paper = hs.paper
        table = ["", "| beta | std of pi (netfeat) | std of pi (paper) | netfeat / paper - 1 |", "|---|---|---|---|"]
        table += [f"| {b:g} | {next(v for k, v in zip(betas, stds) if float(k) == b):.4f} | {p:.4f} | {r:+.0%} |"
                  for b, p, r in zip(paper.paper_betas, paper.paper_std, paper.std_relative_to_paper)]
        detail = (f": the largest beta's std is {ratio:.2f} times the smallest's (paper: "
                  f"{paper.paper_std[-1] / paper.paper_std[0]:.2f}); magnitude means every std within "
                  f"{paper.tolerance:.0%} of the paper's histogram (the black outlines of Fig. histogram_of_probability).")
    return [
        "**Stronger connectivity makes features more alike: the spread of pi_f narrows as connectivity grows "
        f"(Theorem 3, Fig. histogram_of_probability).** {word}{detail} std of pi = "
        + ", ".join(f"{v:.4f}" for v in stds) + f" for beta = {', '.join(betas)}. How much the network evens the "
        "scores out depends on how informative a link is next to a feature (alpha against sigma_vision); "
        "the regime map of docs/casestudy.md shows where the effect lives."
    ] + table


def _corollary_claim(c: CorollaryClaim) -> list[str]:
    """The corollary of Theorem 3 (uniform as good as leverage on a strongly connected team)."""
    def part(k: int) -> str:
        lo, hi = c.interval_95[k]
        ci = "no interval with one seed" if lo is None else f"95% interval ({lo:.3f}, {hi:.3f})"
        return f"{c.leverage_over_uniform_theta[k]:.3f} at beta = {c.betas[k]:g} ({ci})"

    return [
        "**On a strongly connected team uniform sampling does as well as leverage sampling (the corollary after "
        f"Theorem 3).** **{c.verdict}**: mean theta leverage / uniform = {part(0)} and {part(1)}, over "
        f"{c.seeds} paired seeds. Supported means the interval at the smallest beta contains 1 while the one at "
        "the largest lies below 1; not supported means leverage and uniform differ detectably at the smallest beta."
    ]


def _worlds_section(summary: RunSummary, timing: RunTiming) -> list[str]:
    """``run.worlds``: the claims per world/estimator side by side, and the estimator's ms per step."""
    if not summary.worlds:
        return []
    lines = worlds_markdown(summary.worlds)
    est = timing.estimators or {}
    if est:
        lines += ["Estimator time per step (bearing and link fusion, motion step, team marginal; every trial of "
                  "the combination, see timing.json `estimators`):", "",
                  "| world/estimator | ms per step, mean | median |", "|---|---|---|"]
        lines += [f"| {k} | {v.ms_mean:.1f} | {v.ms_median:.1f} |" for k, v in est.items()]
        lines.append("")
    return lines


def _numbers(config: RunConfig, summary: RunSummary, timing: RunTiming) -> list[str]:
    """The report's head and its two tables (per method, per beta)."""
    bm, bb = summary.by_method, summary.by_beta
    sc = config.scenario
    lines = [
        "# netfeat case study report",
        "",
        f"netfeat {summary.netfeat_version}; N = {sc.robots} robots, horizon M = {sc.horizon}, "
        f"{sc.steps} steps, budget {sc.budget} features per step, {config.seeds} seeds from seed {sc.seed}; "
        f"methods compared at beta = {summary.comparison_beta:g}; connectivity study with "
        f"{summary.connectivity_method} at beta in {{{', '.join(bb)}}}. Simulation took "
        f"{timing.elapsed_seconds:.1f} s (see timing.json). `config.toml` reproduces this run.",
        "",
        "## Numbers",
        "",
        "| method | mean theta | final theta | mean psi | mean track length (steps) | selection ms/step "
        "| final ANEES (95% interval) |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, v in bm.items():
        lo, hi = v.nees.interval_95
        track = "-" if v.mean_track_length is None else f"{v.mean_track_length:.2f}"
        flag = "" if lo <= v.nees.final <= hi else " **outside**"
        lines.append(
            f"| {m} | {v.mean_theta:.4f} | {v.final_theta:.4f} | {v.mean_psi:.3f} | {track} | "
            f"{timing.per_method[m].selection_ms_mean:.2f} | {v.nees.final:.2f} ({lo:.2f}, {hi:.2f}){flag} |"
        )
    lines += [
        "",
        "| beta | mean rho_lambda(H_t) | final rho_lambda(H_t) | mean theta | pi mean | pi std | final ANEES |",
        "|---|---|---|---|---|---|---|",
    ]
    for b, v in bb.items():
        hm, hs = (v.histogram.mean, v.histogram.std) if v.histogram is not None else (float("nan"), float("nan"))
        lines.append(
            f"| {b} | {v.mean_spectral:.5f} | {v.final_spectral:.5f} | {v.mean_theta:.4f} | "
            f"{hm:.4f} | {hs:.4f} | {v.nees.final:.2f} |"
        )
    return lines


def _connectivity_claim(c: ConnectivityClaim, betas: list[str]) -> list[str]:
    """Theorem 1's claim on the filter's spectral measure, and on the planned window when measured."""
    line = (f"**Covariance falls as connectivity rises (Theorem 1, Fig. network_connectivity_vs covariance).** "
            f"{_verdict(c.spectral_increases_with_beta)} for the filter's rho_lambda(H_t): means "
            + ", ".join(f"{v:.5f}" for v in c.mean_spectral) + f" for beta = {', '.join(betas)}.")
    if c.planned_trace_inverse is not None and c.planned_spectral is not None:
        line += (
            " On the planned window H(Phi_t): trace of the inverse "
            + ", ".join(f"{v:.4f}" for v in c.planned_trace_inverse)
            + f" ({'monotone' if increasing(c.planned_trace_inverse) else 'not monotone'}), spectral "
            + ", ".join(f"{v:.4f}" for v in c.planned_spectral)
            + f" ({'monotone' if increasing(c.planned_spectral) else 'not monotone'})."
        )
    return [line, ""]


def _claims_section(summary: RunSummary) -> list[str]:
    """"The paper's claims": one paragraph per claim with its verdict."""
    cl, bb = summary.claims, list(summary.by_beta)
    lines = ["", "## The paper's claims", ""]
    if cl.paired_ratios is not None:
        lines += _paired_claims(cl.paired_ratios)
    if len(bb) < 2:  # a trend needs two betas: say so rather than a vacuous "supported"
        lines += ["**Covariance falls as connectivity rises (Theorem 1) and the spread of pi_f narrows as "
                  f"connectivity grows (Theorem 3).** **not tested**: this run has one beta ({', '.join(bb)}).", ""]
    else:
        lines += _connectivity_claim(cl.connectivity_monotone, bb)
        if cl.histogram_spread is not None:
            lines += _histogram_claim(cl.histogram_spread, bb) + [""]
    if cl.uniform_corollary is not None:
        lines += _corollary_claim(cl.uniform_corollary) + [""]
    return lines + [_pooled_nees_claim(summary), "", *_nees_flags(summary)]


def _pooled_nees_claim(summary: RunSummary) -> str:
    """The pooled NEES sentence: pooled over the seeds (the independent units) when the summary says so.

    A summary written before ``nees_pooled.seeds`` pooled its trials as if independent: its sentence
    says so (the trials of one seed share their noise, and that interval is too narrow).
    """
    cl, pooled = summary.claims, summary.nees_pooled
    lo, hi = pooled.interval_95
    where = "inside" if lo <= pooled.final_mean <= hi else "above" if pooled.final_mean > hi else "below"
    head = (f"**The estimator is honest.** {_verdict(cl.estimator_consistent)}: over all {pooled.runs} trials")
    value = (f"the average NEES at the final step is {pooled.final_mean:.2f} for {pooled.dof} degrees of freedom, "
             f"{where} the two-sided 95% interval")
    if pooled.seeds is not None:
        return (f"{head} from {pooled.seeds} seeds, {value} of {pooled.seeds} independent runs, "
                f"chi2(S dof) / S = ({lo:.2f}, {hi:.2f}). The trials of one seed share their noise (common random "
                "numbers), so each seed's trials are averaged first and the seed means pooled; a seed's mean varies "
                "at most as much as one run, so this interval is exact for one trial a seed and conservative for "
                "more. Per-group values are in the tables.")
    seeds = {s for g in (*summary.by_method.values(), *summary.by_beta.values()) for s in g.seeds}
    shared = (f" The {pooled.runs} trials come from {len(seeds)} seeds: the trials of one seed share their "
              "noise (common random numbers), so they are not independent, and this interval, which assumes "
              "they are, is too narrow; each group's own interval, over independent seeds, is the one to read."
              if 0 < len(seeds) < pooled.runs else "")
    return (f"{head}, {value} chi2(R dof) / R = ({lo:.2f}, {hi:.2f}); "
            "per-group values are in the tables (few seeds each, so each group's own interval is wide)." + shared)


def _figures_section(seed: int, extras: dict) -> list[str]:
    """The figures, the scene view and the trajectories."""
    lines = ["## Figures", ""]
    for stem, what in FIGURES.items():
        lines += [f"### {what}", "", f"![{stem}]({stem}.png)", "", f"PDF: [{stem}.pdf]({stem}.pdf)", ""]
    if extras.get("scene"):
        s = extras["scene"]
        lines += [f"### The scene at step {s['step']} (seed {seed}, leverage)", "", "![scene](scene.png)", ""]
        lines += ["Interactive view: [scene.html](scene.html) (self-contained, opens offline).", ""]
    if extras.get("trajectories"):
        lines += [
            "## Trajectories",
            "",
            f"`trajectories/` holds each robot's true and estimated trajectory (seed {extras['trajectories']['seed']}) "
            "in TUM format, each method beside its own truth (the loop is closed, so every method's robots move "
            "differently): `evo_ape tum trajectories/leverage_truth_robot00.txt trajectories/leverage_robot00.txt`.",
            "",
        ]
    return lines


def report_markdown(config: RunConfig, summary: RunSummary, timing: RunTiming, extras: dict) -> str:
    """``report.md``'s text (without the decentralized section): numbers, claims, worlds, figures."""
    lines = _numbers(config, summary, timing) + _claims_section(summary) + _worlds_section(summary, timing)
    return "\n".join(lines + _figures_section(config.scenario.seed, extras))


def _ci(p: VsUniform) -> str:
    if p.ci_95 is None:
        return f"{p.mean:+.3g}"
    return f"{p.mean:+.3g} [{p.ci_95[0]:+.3g}, {p.ci_95[1]:+.3g}]"


def _nan(v: float | None) -> float:
    return float("nan") if v is None else v


def worlds_markdown(claims: dict[str, WorldClaims]) -> list[str]:
    """Markdown lines of the report section for :func:`~netfeat.experiments.casestudy.nonlinear.nonlinear_claims` output (worlds side by side)."""
    if not claims:
        return []
    labels = list(claims)
    lines = ["## Linear and nonlinear worlds, filter and iSAM2", ""]
    lines.append("Same seeds in every column. The difference to uniform is paired by seed, mean and 95% t interval "
                 "(negative: better than uniform).")
    lines.append("")
    methods = sorted({m for c in claims.values() for m in c.methods}, key=lambda m: (m == "uniform", m))
    for q, key in (("theta", "mean_theta"), ("psi", "mean_psi")):
        lines.append(f"| {q} (mean over steps) | " + " | ".join(labels) + " |")
        lines.append("|---|" + "---|" * len(labels))
        for m in methods:
            cells = []
            for lab in labels:
                c = claims[lab]
                if m not in c.methods:
                    cells.append("-")
                    continue
                cell = f"{getattr(c.methods[m], key):.4g}"
                if m in c.vs_uniform:
                    cell += f"; vs uniform {_ci(c.vs_uniform[m][q])}"
                cells.append(cell)
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
        lines.append("")
    a = {lab: claims[lab].anees for lab in labels}
    lines.append("| consistency | " + " | ".join(labels) + " |")
    lines.append("|---|" + "---|" * len(labels))
    lines.append("| final NEES, mean (95% interval); median | " + " | ".join(
        f"{a[l].final:.3g} ({a[l].interval_95[0]:.3g}-{a[l].interval_95[1]:.3g}); {_nan(a[l].final_median):.3g}"
        for l in labels) + " |")
    lines.append("| NEES / dof, final mean; final median; mean over all steps | " + " | ".join(
        f"{a[l].final_over_dof:.2f}; {_nan(a[l].final_median_over_dof):.2f}; {a[l].mean_over_dof:.2f}"
        for l in labels) + " |")
    lines.append("| runs above a single run's 97.5% quantile | " + " | ".join(
        f"{a[l].runs_above_97_5 or 0} of {a[l].runs}" for l in labels) + " |")
    lines.append("| covariance falls as connectivity rises | " + " | ".join(
        {"supported": "yes", "not tested": "n/a"}.get(claims[l].covariance_vs_beta.verdict, "no") for l in labels) + " |")
    lines.append("")
    for lab in labels:
        c = claims[lab]
        verdicts = [f"{m} {row[q].verdict} uniform on {q} (ratio {row[q].ratio:.2f})"
                    for m, row in c.vs_uniform.items() for q in ("theta", "psi")]
        an = c.anees
        cons = ("consistent" if an.verdict == "consistent" else
                f"{an.verdict} by a factor {an.final_over_dof:.2f} at the final step")
        lines.append(f"- **{lab}** (sigma_angle = {c.sigma_angle:g} rad): " + "; ".join(verdicts)
                     + f". ANEES over {an.runs} runs: {cons} (median NEES / dof"
                     f" {_nan(an.final_median_over_dof):.2f}).")
    lines.append("")
    return lines


def decentral_markdown(errors: ScoreErrors | None = None, accuracy: dict | None = None,
                       costs: MessageCosts | None = None) -> list[str]:
    """Markdown lines for the run report: the three figures of merit and their targets."""
    lines: list[str] = []
    if errors is not None:
        lines += ["### Decentralized scores against central ones", "",
                  f"{errors.problems} planning problems, shared term from "
                  f"{'the tree sums' if errors.rounds is None else str(errors.rounds) + ' consensus rounds'}, "
                  f"outside = {errors.outside}.", "",
                  "| hops | median rel. error of r_f | 90th percentile | median, exact shared term |", "|---|---|---|---|"]
        for h, a, b, c in zip(errors.hops, errors.median, errors.p90, errors.median_t):
            lines.append(f"| {h} | {a:.4f} | {b:.4f} | {c:.4f} |")
        lines.append("")
    if accuracy:
        lines += ["### Accuracy (95% CI over seeds)", "",
                  "| method | mean theta | mean psi | features per step | bytes per robot per step |", "|---|---|---|---|---|"]
        for m, v in accuracy.items():
            th, ps = v["mean_theta"], v["mean_psi"]
            sent = "" if not v.get("messages") else f"{v['messages']['bytes_per_robot']:.3g}"
            lines.append(f"| {m} | {th.mean:.4f} [{th.low:.4f}, {th.high:.4f}] | "
                         f"{ps.mean:.3f} [{ps.low:.3f}, {ps.high:.3f}] | {v['selected_per_step']:.2f} | {sent} |")
        if "decentralized-leverage" in accuracy and "leverage" in accuracy:
            d = accuracy["decentralized-leverage"]["mean_theta"].mean
            c = accuracy["leverage"]["mean_theta"].mean
            gap = d / c - 1.0
            lines += ["", f"Target: mean theta within 5% of central leverage: {100 * gap:+.1f}% "
                          f"({'met' if abs(gap) <= 0.05 else 'missed'})."]
        lines.append("")
    if costs is not None:
        lines += ["### Bytes per robot per step", "", "| N | decentralized | central (relayed to a centre) | candidates per robot | mean degree |",
                  "|---|---|---|---|---|"]
        for row in zip(costs.robots, costs.decentralized, costs.central, costs.candidates_per_robot, costs.degree):
            lines.append(f"| {row[0]} | {row[1]:.4g} | {row[2]:.4g} | {row[3]:.2f} | {row[4]:.2f} |")
        R = costs.robots
        if 30 in R and 100 in R:
            a, b = R.index(30), R.index(100)
            g = costs.decentralized[b] / costs.decentralized[a] - 1.0
            gc = costs.central[b] / costs.central[a] - 1.0
            lines += ["", f"Target: flat within 20% from N = 30 to 100: decentralized {100 * g:+.1f}% "
                          f"({'met' if abs(g) <= 0.2 else 'missed'}); central {100 * gc:+.1f}%."]
        lines.append("")
    return lines


def decentral_section(scenario: PaperScenario, messages: dict[str, float] | None, merit: DecentralFigures) -> list[str]:
    """The run report's decentralized section (its figure ``decentral.png`` is drawn by :mod:`~netfeat.experiments.casestudy.report`).

    ``merit`` is :func:`~netfeat.experiments.casestudy.decentralized.report_figures_of_merit` of the run's scenario (computed with the
    run); ``messages`` is the run's own ``by_method.<m>.messages``.  Computes nothing.
    """
    errors, costs = merit.errors, merit.costs
    lines = ["## Decentralized selection (`decentralized-leverage`)", "",
             f"comm_range = {scenario.comm_range:g}, hops = {scenario.hops}. "
             "The figure's numbers are a small check made for this report (docs/decentralized.md has the 10-seed ones).", ""]
    if messages:
        lines += [f"In this run each robot sent {messages['bytes_per_robot']:.4g} bytes in "
                  f"{messages['messages_per_robot']:.4g} messages over {messages['rounds']:.4g} rounds per step "
                  "(`summary.json`: `by_method.decentralized-leverage.messages`).", ""]
    lines += decentral_markdown(errors, None, costs)
    return lines + ["![decentral](decentral.png)", "", "PDF: [decentral.pdf](decentral.pdf)", ""]

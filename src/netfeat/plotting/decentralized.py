"""The figure of decentralized selection: score error against hops, bytes against N.

Numbers come from :mod:`netfeat.experiments.casestudy.decentralized`; nothing here computes results.
"""

from __future__ import annotations

from typing import Any

__all__ = ["plot_error_vs_hops_on_axes", "plot_bytes_vs_robots_on_axes", "decentral_figure"]


def plot_error_vs_hops_on_axes(ax, errors: Any) -> None:
    """Median (and 90th percentile) relative error of the local scores against ``hops``.

    ``errors`` is :func:`netfeat.experiments.casestudy.decentralized.score_errors`'s result (a ``ScoreErrors``:
    ``hops``, ``median``, ``p90``, ``median_t``).
    """
    h = list(errors.hops)
    ax.semilogy(h, errors.median, "o-", color="C0", label="median, the robots' shared term")
    ax.semilogy(h, errors.p90, "s--", color="C0", alpha=0.6, label="90th percentile")
    ax.semilogy(h, errors.median_t, "^:", color="C1", label="median, exact shared term")
    ax.set_xticks(h)
    ax.set_xlabel("hops h")
    ax.set_ylabel("|r_f local - r_f| / r_f")
    ax.set_title("local vs central leverage scores")
    ax.legend(fontsize="small")


def plot_bytes_vs_robots_on_axes(ax, costs: Any) -> None:
    """Bytes per robot per step against N, decentralized and central (log-log).

    ``costs`` is :func:`netfeat.experiments.casestudy.decentralized.message_costs`'s result (a ``MessageCosts``:
    ``robots``, ``decentralized``, ``central``, ``hops``, ``comm_range``).
    """
    N = list(costs.robots)
    ax.loglog(N, costs.decentralized, "o-", color="C0", label=f"decentralized-leverage (h = {costs.hops})")
    ax.loglog(N, costs.central, "s-", color="C3", label="central (relayed to a centre)")
    ax.set_xticks(N)
    ax.set_xticklabels([str(n) for n in N])
    ax.set_xlabel("robots N")
    ax.set_ylabel("bytes per robot per step")
    ax.set_title(f"communication, comm_range = {costs.comm_range:g}")
    ax.legend(fontsize="small")


def decentral_figure(errors: Any, costs: Any):
    """The report's figure: error against hops (left), bytes per robot against N (right)."""
    from .figures import new_figure

    fig, (a, b) = new_figure(width=10.0, height=4.0, ncols=2)
    plot_error_vs_hops_on_axes(a, errors)
    plot_bytes_vs_robots_on_axes(b, costs)
    return fig

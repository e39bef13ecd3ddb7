"""Command line: ``netfeat problem|scores|select|run|bench|sweep``.

Thin by design: it parses arguments, calls the library and prints.  Every
:class:`~netfeat.errors.NetfeatError` (a ``ValueError``) becomes one line on
stderr and exit status 2; nothing is left half-written.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from typing import Any, Sequence

from .errors import NetfeatError

__all__ = ["main", "build_parser", "interrupted"]


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(2, f"{self.prog}: error: {message}\n")


def _dump(obj: Any) -> str:
    return json.dumps(obj, indent=None, allow_nan=False)


def _cmd_problem_random(a: argparse.Namespace) -> int:
    from ._outputs import check_output_file
    from .io import save_problem
    from .scenarios import random_scene

    check_output_file(a.output, "-o")
    if a.landmarks is not None and a.landmarks_per_robot is not None:
        raise NetfeatError("Give --landmarks (total) or --landmarks-per-robot, not both.")
    scene = random_scene(a.robots, a.horizon, 50 if a.landmarks is None else a.landmarks, a.seed, fov_deg=a.fov,
                         max_range=a.range, sigma_vision=a.sigma_vision, alpha=a.alpha, beta=a.beta,
                         landmarks_per_robot=a.landmarks_per_robot, min_link_weight=a.min_link_weight,
                         comm_range=a.comm_range)
    problem = scene.build_problem()
    save_problem(a.output, problem, version=3 if a.format_version == 3 else None)
    print(f"wrote {a.output}: n = {problem.n} states, m = {problem.m} candidate features "
          f"({len(problem.rejected)} landmarks left out: not seen from two non-parallel bearings)")
    return 0


def _cmd_scores(a: argparse.Namespace) -> int:
    from .io import load_problem
    from .scores import leverage_scores

    problem = load_problem(a.file)
    s = leverage_scores(problem, solver=a.solver, sketch_size=a.sketch_size, rng=a.seed)
    if a.json:
        print(_dump({"scores": s.r.tolist(), "pi": s.pi.tolist(), "solver": s.solver, "sketch_size": s.sketch_size}))
    else:
        print(f"n = {problem.n}, m = {problem.m}, sum r_f = {s.r.sum():.6f} (solver {s.solver}"
              + (f", sketch size {s.sketch_size})" if s.sketch_size else ")"))
        print(f"{'pos':>5} {'id':>6} {'r_f':>12} {'pi_f':>12}")
        ids = problem.features.ids  # always set (0..m-1 by default)
        assert ids is not None
        for f in range(problem.m):
            print(f"{f:5d} {int(ids[f]):6d} {s.r[f]:12.6f} {s.pi[f]:12.6f}")
    return 0


def _cmd_select(a: argparse.Namespace) -> int:
    from .io import load_problem
    from .measures import all_measures
    from .selection import SELECTORS, get_selector, selector_options

    problem = load_problem(a.file)
    if a.hops is not None:
        _check_hops(a.hops, problem)
    options = selector_options(SELECTORS[a.method])
    params: dict[str, Any] = {}
    for name, value in (("measure", a.measure), ("draws", a.draws), ("reweight", a.reweight or None),
                        ("epsilon", a.epsilon), ("hops", a.hops),
                        ("solver", None if a.solver == "auto" else a.solver), ("sketch_size", a.sketch_size)):
        if value is None:
            continue
        if name not in options:
            takers = ", ".join(m for m, cls in SELECTORS.items() if name in selector_options(cls))
            raise NetfeatError(f"--{name.replace('_', '-')} applies to {takers}, not to '{a.method}'.")
        params[name] = value
    if a.budget is None and a.draws is None:
        raise NetfeatError("--budget is required (or --draws, the number of draws of leverage or uniform).")
    selector = get_selector(a.method, **params)
    sel = selector.select(problem, a.budget, rng=a.seed)
    if a.draws is not None and a.budget is not None and len(sel.selected) < a.budget:
        _say_note(f"--draws {a.draws} gave {len(sel.selected)} distinct features, fewer than --budget {a.budget}.")
    if problem.is_sparse:
        from .measures.sparse import sparse_measures

        before = sparse_measures(problem.prior, problem.ordering)
    else:
        before = all_measures(problem.prior)
    out = sel.to_dict()
    out["measures_before"] = before
    if a.json:
        print(_dump(out))
    else:
        print(f"method {sel.method} {sel.params}: {len(sel.selected)} of {problem.m} features in {sel.seconds * 1e3:.1f} ms")
        print("selected (positions, pick order):", " ".join(map(str, sel.selected)))
        print(f"{'measure':<14} {'before':>14} {'after':>14}")
        for k in ("logdet", "trace_inverse", "spectral"):
            print(f"{k:<14} {before[k]:14.6g} {sel.measures[k]:14.6g}")
        print(f"certificate lambda_min(H(Theta)^-1/2 H(Phi) H(Theta)^-1/2) = {sel.certificate:.6g}")
    return 0


def _check_hops(hops: int, problem) -> None:
    """``--hops`` in [1, N]: more hops than the link graph's diameter (at most N - 1) change nothing,
    and the neighbourhood search is linear in hops."""
    from .validation import check_int

    pos = (problem.scene or {}).get("positions")
    import numpy as np

    robots = int(np.shape(pos)[1]) if pos is not None and np.ndim(pos) == 3 else max(1, problem.n // 3)
    try:
        check_int(hops, "hops", low=1, high=max(1, robots))
    except NetfeatError as exc:
        raise NetfeatError(f"{exc} A team of {robots} robots has a link graph of diameter at most {robots - 1}; "
                           "more hops change nothing.") from None


def _add_solver_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--solver", default="auto", choices=["auto", "dense", "sparse", "sketch"],
                   help="how leverage scores are computed (default auto: by size and sparsity)")
    p.add_argument("--sketch-size", type=int, default=None, metavar="K",
                   help="probes of the sketch solver (default 64)")


def _add_select_parser(sub: Any) -> None:
    """The ``select`` sub-command."""
    from .measures import MEASURES
    from .selection import SELECTORS

    se = sub.add_parser("select", help="select features from a problem file",
                        description="Select features from a problem file with one method; print the picks, the "
                                    "measures before and after, and the certificate.")
    se.add_argument("file", help="a problem file (netfeat-problem-v1, -v2 or -v3 .npz)")
    se.add_argument("--method", required=True, choices=list(SELECTORS), metavar="NAME",
                    help=f"one of: {', '.join(SELECTORS)}")
    se.add_argument("--budget", type=int, default=None,
                    help="number of features to select, 1..m (required unless --draws is given)")
    se.add_argument("--draws", type=int, default=None,
                    help="leverage, uniform: exactly q draws (Algorithm 1); with --budget, stop at budget distinct")
    se.add_argument("--measure", default=None, choices=list(MEASURES),
                    help="greedy, lazy-greedy, stochastic-greedy: objective (default logdet)")
    se.add_argument("--epsilon", type=float, default=None, help="stochastic-greedy accuracy (default 0.1)")
    se.add_argument("--reweight", action="store_true", help="samplers: Spielman-Srivastava weights 1/(q pi_f)")
    se.add_argument("--hops", type=int, default=None, help="decentralized-leverage: neighbourhood radius in hops (default 2)")
    se.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    _add_solver_arguments(se)
    se.add_argument("--json", action="store_true", help="print one JSON object")
    se.set_defaults(func=_cmd_select)


def build_parser() -> argparse.ArgumentParser:
    """The ``netfeat`` argument parser.

    Returns
    -------
    argparse.ArgumentParser
        The parser, with every sub-command.
    """
    from ._version import __version__

    p = _Parser(prog="netfeat", description="Networked visual feature selection for robot teams.",
                epilog="Problem files are netfeat-problem-v1 (dense prior), netfeat-problem-v2 (sparse CSR "
                       "prior) or netfeat-problem-v3 (blocks as low-rank factors) .npz files; every command reads "
                       "all three.")
    p.add_argument("--version", action="version", version=f"netfeat {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    pr = sub.add_parser("problem", help="make or export selection problems (netfeat-problem-v1, -v2 or -v3 files)",
                        description="Make a selection problem and write it as a problem file (v1 dense, v2 sparse, "
                                    "v3 low-rank factors).")
    prs = pr.add_subparsers(dest="problem_command", required=True, parser_class=_Parser)
    r = prs.add_parser("random", help="a random scene written as a problem file")
    r.add_argument("--robots", type=int, default=3, help="number of robots N (default 3)")
    r.add_argument("--horizon", type=int, default=5, help="horizon M (default 5)")
    r.add_argument("--landmarks", type=int, default=None, help="number of landmarks in all (default 50)")
    r.add_argument("--landmarks-per-robot", type=float, default=None, metavar="K",
                   help="K N landmarks instead (constant density as N grows)")
    r.add_argument("--min-link-weight", type=float, default=None, metavar="W",
                   help="drop network links weaker than W alpha (default 1e-9)")
    r.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    r.add_argument("--fov", type=float, default=90.0, help="camera field of view, degrees (default 90)")
    r.add_argument("--range", type=float, default=8.0, help="camera range (default 8)")
    r.add_argument("--sigma-vision", type=float, default=0.05, help="bearing noise sigma (default 0.05)")
    r.add_argument("--alpha", type=float, default=1.0, help="network weight scale alpha (default 1)")
    r.add_argument("--beta", type=float, default=1.0, help="network weight decay beta (default 1)")
    r.add_argument("--comm-range", type=float, default=float("inf"),
                   help="communication range: robots link only while closer than this (default inf)")
    r.add_argument("--format-version", type=int, choices=(1, 3), default=1,
                   help="1: netfeat-problem-v1 (v2 for a sparse prior; default); 3: netfeat-problem-v3, "
                        "blocks as low-rank factors")
    r.add_argument("-o", "--output", required=True, help="output .npz file")
    r.set_defaults(func=_cmd_problem_random)

    s = sub.add_parser("scores", help="leverage scores r_f and probabilities pi_f of a problem file",
                       description="Leverage scores r_f (Definition 1) and probabilities pi_f = r_f / n of every "
                                   "candidate of a problem file.")
    s.add_argument("file", help="a problem file (netfeat-problem-v1, -v2 or -v3 .npz)")
    s.add_argument("--json", action="store_true", help='print {"scores": [...], "pi": [...], "solver": ...}')
    _add_solver_arguments(s)
    s.add_argument("--seed", type=int, default=0, help="random seed of the sketch (default 0)")
    s.set_defaults(func=_cmd_scores)

    _add_select_parser(sub)

    # The sub-commands of the layers above the core: one static list, no loading by name.
    from .bench import cli as bench_cli
    from .experiments.casestudy import cli as experiments_cli
    from .experiments.stereo import cli as stereo_cli
    from .experiments.sweep import cli as sweep_cli
    from .experiments.vio import cli as vio_cli

    ex = prs.add_parser("export", help="write the case study's problem at one step as a problem file")
    experiments_cli.add_export_arguments(ex)
    ex.set_defaults(func=experiments_cli.export_command)
    for name, help_, add_arguments, command in (
        ("run", "the paper's case study end to end: figures, summary.json, report.md",
         experiments_cli.add_run_arguments, experiments_cli.run_command),
        ("bench", "time the kernels against the speed targets and a naive dense reference",
         bench_cli.add_arguments, bench_cli.run_command),
        ("sweep", "Monte Carlo sweep over a grid of scenarios x seeds (resumable; local or Dask)",
         sweep_cli.add_arguments, sweep_cli.run_command),
        ("stereo", "anticipatory selection on a real stereo stream (KITTI 00), scored against ground truth",
         stereo_cli.add_arguments, stereo_cli.run_command),
        ("vio", "anticipatory selection on a real visual-inertial stream (EuRoC V1_01, monocular + IMU)",
         vio_cli.add_arguments, vio_cli.run_command),
    ):
        q = sub.add_parser(name, help=help_, description=help_[0].upper() + help_[1:] + ".")
        add_arguments(q)
        q.set_defaults(func=command)
    return p


def _say_note(message: str) -> None:
    """One line on stderr about a result the flags shaped (never an error)."""
    try:
        print(f"netfeat: note: {message}", file=sys.stderr)
    except (OSError, AttributeError):
        pass


def _say_error(message: str) -> None:
    try:
        print(f"netfeat: error: {message}", file=sys.stderr)
    except (OSError, AttributeError):  # stderr closed or full too: the exit status alone tells
        pass


def _silence_stdout() -> None:
    """Point fd 1 at /dev/null so the interpreter's final flush cannot fail a second time."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:
        pass


def interrupted() -> int:
    """Say ``netfeat: interrupted`` on stderr (if it is open) and return exit status 130 (Ctrl-C, SIGTERM).

    Returns
    -------
    int
        130.
    """
    try:
        print("netfeat: interrupted", file=sys.stderr)
    except (OSError, AttributeError, KeyboardInterrupt):
        pass
    return 130


def _sigterm(signum, frame):  # SIGTERM is handled as Ctrl-C: partial outputs are removed
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``netfeat`` command; returns the exit status.

    Exit status 2 with one line on stderr for bad input, an output that cannot be written
    (standard output closed or full, a refused path) and a request larger than the machine's
    memory; 130 for Ctrl-C or SIGTERM; quiet exit 0 when the reader of a pipe has gone (EPIPE).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (``sys.argv[1:]`` by default).

    Returns
    -------
    int
        The exit status: 0, 1 (failed sweep trials), 2 (refused) or 130 (interrupted).
    """
    try:  # start-up: imports and the parser, before the SIGTERM handler; Ctrl-C here is one line too
        from ._outputs import describe_os_error, stdout_is_open

        if not stdout_is_open():
            _say_error("standard output is closed; redirect it to a file or /dev/null instead of closing it (>&-).")
            return 2
        args = build_parser().parse_args(argv)
    except KeyboardInterrupt:
        return interrupted()
    try:
        previous = signal.signal(signal.SIGTERM, _sigterm)
    except ValueError:  # not the main thread (an embedding application): keep its handler
        previous = None
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # surface EPIPE / ENOSPC here, not in the interpreter's exit
        return status
    except NetfeatError as exc:
        _say_error(str(exc))
        return 2
    except KeyboardInterrupt:
        return interrupted()
    except BrokenPipeError:
        _silence_stdout()  # the reader (head) has what it wanted
        return 0
    except MemoryError:
        _say_error("out of memory: the request needs more than this machine has available; lower its size (the "
                   "problem's robots, horizon or landmarks, --sketch-size, --seeds) or use a larger machine.")
        return 2
    except OSError as exc:
        _silence_stdout()
        where = f"'{exc.filename}'" if exc.filename else "writing standard output"
        _say_error(f"{where}: {describe_os_error(exc)}.")
        return 2
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The command line's flags say what they do: help lines, and no flag that is silently ignored."""

from __future__ import annotations

import json

import pytest

import netfeat as nf
from netfeat.cli import build_parser, main


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "scene.npz"
    nf.save_problem(path, nf.random_problem(robots=3, horizon=4, landmarks=60, rng=0))
    return str(path)


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err


def test_top_level_help_names_every_problem_file_version():
    text = " ".join(build_parser().format_help().split())  # argparse wraps the epilog
    assert all(f"netfeat-problem-v{v}" in text for v in (1, 2, 3))


@pytest.mark.parametrize("command", ["run", "select", "scores", "bench", "sweep"])
def test_every_command_has_a_description(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    lines = capsys.readouterr().out.splitlines()
    blank = lines.index("")  # the usage ends at the first blank line; the description follows it
    assert lines[blank + 1].strip() and not lines[blank + 1].startswith(("positional", "options")), lines[:8]


def test_select_file_argument_has_help(capsys):
    with pytest.raises(SystemExit):
        main(["select", "--help"])
    assert "a problem file (netfeat-problem-v1, -v2 or -v3 .npz)" in " ".join(capsys.readouterr().out.split())


def test_measure_is_refused_where_it_would_be_ignored(problem_file, capsys):
    _one_line_error(capsys, ["select", problem_file, "--method", "uniform", "--budget", "3", "--measure", "trace"],
                    "--measure applies to greedy, lazy-greedy, stochastic-greedy, not to 'uniform'")


def test_greedy_without_measure_is_logdet(problem_file, capsys):
    assert main(["select", problem_file, "--method", "greedy", "--budget", "3", "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    assert main(["select", problem_file, "--method", "greedy", "--budget", "3", "--measure", "logdet", "--json"]) == 0
    explicit = json.loads(capsys.readouterr().out)
    assert plain["selected"] == explicit["selected"] and plain["params"] == explicit["params"]


def test_budget_or_draws_is_required(problem_file, capsys):
    _one_line_error(capsys, ["select", problem_file, "--method", "leverage"], "--budget is required")


def test_draws_alone_make_exactly_q_draws(problem_file, capsys):
    assert main(["select", problem_file, "--method", "leverage", "--draws", "4", "--seed", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 1 <= len(out["selected"]) <= 4 and out["params"]["draws"] == 4


def test_draws_that_fall_short_of_the_budget_say_so(problem_file, capsys):
    assert main(["select", problem_file, "--method", "uniform", "--budget", "10", "--draws", "2", "--json"]) == 0
    captured = capsys.readouterr()
    picked = len(json.loads(captured.out)["selected"])
    assert picked <= 2
    assert captured.err == f"netfeat: note: --draws 2 gave {picked} distinct features, fewer than --budget 10.\n"


def test_draws_that_reach_the_budget_say_nothing(problem_file, capsys):
    assert main(["select", problem_file, "--method", "uniform", "--budget", "2", "--draws", "60", "--json"]) == 0
    captured = capsys.readouterr()
    assert len(json.loads(captured.out)["selected"]) == 2 and captured.err == ""


def test_bench_draws_no_plot_unless_asked():
    args = build_parser().parse_args(["bench", "--quick"])
    assert args.plot is None

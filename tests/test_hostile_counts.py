"""Issue 29, cause 7: every count is bounded where it is read, in the library as on the command line.

``select --draws 10**12`` and ``DecentralizedLeverage(hops=10**6)`` (or ``rounds=10**12``) ran on;
the CLI bounded ``--hops`` but the library did not.
"""

from __future__ import annotations

import pytest

import netfeat as nf
from netfeat.cli import main
from netfeat.errors import InputError
from netfeat.io import save_problem
from netfeat.selection import get_selector
from netfeat.selection.decentralized import MAX_CONSENSUS_ROUNDS
from netfeat.selection.sampling import MAX_DRAWS


@pytest.fixture(scope="module")
def team():
    return nf.random_problem(robots=3, horizon=2, landmarks=30, rng=0)


@pytest.mark.parametrize("hops", [4, 10**6, 10**30])
def test_library_refuses_hops_beyond_the_team(team, hops):
    with pytest.raises(InputError, match=r"'hops' parameter must be an int in the range \[1, 3\]"):
        get_selector("decentralized-leverage", hops=hops).select(team, 3, rng=0)


def test_hops_up_to_the_team_size_still_select(team):
    for hops in (1, 2, 3):
        assert len(get_selector("decentralized-leverage", hops=hops).select(team, 3, rng=0).selected) == 3


@pytest.mark.parametrize("rounds", [MAX_CONSENSUS_ROUNDS + 1, 10**12])
def test_library_refuses_runaway_consensus_rounds(rounds):
    with pytest.raises(InputError, match="'rounds' parameter must be an int in the range"):
        get_selector("decentralized-leverage", rounds=rounds)


@pytest.mark.parametrize("method", ["leverage", "uniform"])
@pytest.mark.parametrize("draws", [MAX_DRAWS + 1, 10**12])
def test_library_refuses_runaway_draws(method, draws):
    with pytest.raises(InputError, match="'draws' parameter must be an int in the range"):
        get_selector(method, draws=draws)


def test_draws_at_the_bound_are_accepted():
    assert get_selector("leverage", draws=MAX_DRAWS).draws == MAX_DRAWS


@pytest.mark.parametrize("argv", [["--method", "leverage", "--draws", str(10**12)],
                                  ["--method", "uniform", "--draws", str(10**12), "--budget", "3"],
                                  ["--method", "leverage", "--budget", str(10**30)]])
def test_cli_select_refuses_runaway_counts(team, tmp_path, capsys, argv):
    path = save_problem(tmp_path / "p.npz", team)
    assert main(["select", str(path)] + argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "must be an int in the range" in err

"""Decentralized leverage selection and the communication range (issue 13)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import netfeat as nf
from netfeat.errors import ConfigError, InputError
from netfeat.models.network import exponential_weights, link_mask
from netfeat.scenarios import random_problem, random_scene
from netfeat.scenarios.paper import PaperScenario
from netfeat.selection.decentralized import (
    DecentralizedLeverage,
    MessageNetwork,
    Robot,
    central_message_cost,
    knowledge_from_problem,
    run_team,
)


def _central_t(problem):
    """Dense brute force: Sigma = H(Theta)^-1 and t_f = Tr(Sigma H^f), and r_f (eq. lever_score)."""
    H = problem.information(None)
    sigma = np.linalg.inv(H)
    t = np.array([np.trace(sigma @ problem.features.dense(f)) for f in range(problem.m)])
    r = np.trace(sigma @ problem.prior) / problem.m + t
    return t, r


def _line_problem(seed, robots=7, comm_range=2.5, landmarks=150, horizon=3):
    return random_problem(robots=robots, horizon=horizon, landmarks=landmarks, rng=seed, comm_range=comm_range)


def _hop_distances(knowledge):
    N = len(knowledge)
    D = np.full((N, N), -1)
    for s in range(N):
        D[s, s] = 0
        fr = [s]
        while fr:
            nx = []
            for a in fr:
                for b in knowledge[a].neighbours:
                    if D[s, b] < 0:
                        D[s, b] = D[s, a] + 1
                        nx.append(int(b))
            fr = nx
    return D


# -- the communication range -------------------------------------------------------------------
def test_link_mask_is_strict_distance_test_against_brute_force():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 4, size=(3, 6, 3))
    x[0, 1] = x[0, 0] + [2.0, 0, 0]  # exactly at the range: no link (d < R is strict)
    mask = link_mask(x, 2.0)
    for k in range(3):
        for i in range(6):
            for j in range(6):
                d = np.linalg.norm(x[k, i] - x[k, j])
                assert mask[k, i, j] == (i != j and d < 2.0)
    w = exponential_weights(x, 1.0, 1.0, comm_range=2.0)
    assert np.array_equal(w > 0, mask)
    np.testing.assert_array_equal(exponential_weights(x, 1.0, 1.0, comm_range=np.inf), exponential_weights(x, 1.0, 1.0))


def test_comm_range_inf_and_far_range_leave_problem_unchanged_and_finite_range_cuts_links():
    base = random_scene(4, 3, 40, rng=3).build_problem()
    far = random_scene(4, 3, 40, rng=3, comm_range=1e9).build_problem()
    np.testing.assert_array_equal(base.prior, far.prior)
    near = random_scene(4, 3, 40, rng=3, comm_range=1.0).build_problem()
    pos = base.scene["positions"]
    N = pos.shape[1]
    for k in range(pos.shape[0]):
        for i in range(N):
            for j in range(i + 1, N):
                a, b = 3 * (N * k + i), 3 * (N * k + j)
                d = np.linalg.norm(pos[k, i] - pos[k, j])
                if d < 1.0:
                    assert near.network[a, b] == base.network[a, b] != 0
                else:
                    assert near.network[a, b] == 0


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), "far"])
def test_bad_comm_range_is_refused(bad):
    with pytest.raises(InputError, match="comm_range"):
        random_scene(3, 2, 10, rng=0, comm_range=bad)
    with pytest.raises(ConfigError, match="comm_range"):
        PaperScenario(comm_range=bad)


def test_bad_hops_and_selector_parameters_are_refused():
    with pytest.raises(ConfigError, match="hops"):
        PaperScenario(hops=0)
    with pytest.raises(InputError, match="hops"):
        DecentralizedLeverage(hops=0)
    with pytest.raises(InputError, match="outside"):
        DecentralizedLeverage(outside="ignore")
    fs = nf.FeatureSet.from_blocks(3, [np.array([0, 1])], [np.eye(2)])
    with pytest.raises(InputError, match="positions"):
        DecentralizedLeverage().select(nf.Problem(np.eye(3), fs), 1)


# -- ownership and locality ----------------------------------------------------------------------
@pytest.mark.parametrize("hops", [1, pytest.param(2, marks=pytest.mark.slow), 9])
def test_ownership_agreed_among_the_observers_each_robot_hears_of(hops):
    """Robot c claims f when it has the most observations of f among the observers within h hops of
    it (ties to the lowest id); with h at least the diameter that is the global rule."""
    p = _line_problem(1)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    team = run_team(kn, p.m, 5, hops=hops, rng=0, keys=np.ones(p.m))
    counts = p.scene["visible"].sum(axis=1)  # (m, N) observations per robot in the window
    claims = 0
    for f in range(p.m):
        claimants = []
        for c in np.flatnonzero(counts[f] > 0):
            heard = np.flatnonzero((counts[f] > 0) & (D[c] >= 0) & (D[c] <= hops))
            best = heard[counts[f, heard] == counts[f, heard].max()]
            if best[0] == c:
                claimants.append(c)
        assert team.owner[f] in claimants
        claims += len(claimants)
        if hops >= D.max() and not np.any(D < 0):
            assert claimants == [np.flatnonzero(counts[f] == counts[f].max())[0]]
    assert claims >= p.m


def test_knowledge_holds_no_view_of_the_global_problem():
    p = _line_problem(2)
    kn = knowledge_from_problem(p)
    globals_ = [p.prior, p.network, p.dynamics, p.features.block, p.features.index]
    N = len(kn)
    for k in kn:
        arrays = list(k.prior_blocks.values()) + list(k.links.values())
        arrays += [a for e in k.encodings for a in e.values() if isinstance(a, np.ndarray)]
        arrays += [a for a in (k.sigma0, k.process_noise, k.transition) if a is not None]
        for a in arrays:
            assert isinstance(a, np.ndarray) and a.size < p.n * p.n
            assert not any(np.shares_memory(a, g) for g in globals_ if g is not None)
        for e in k.encodings:  # only its own observations
            assert np.all(e["pairs"] % N == k.robot)
        robot = Robot(k, 2, "condition")
        for value in vars(robot).values():
            assert not isinstance(value, (nf.Problem, nf.FeatureSet, list)) or value == []


def test_each_robot_sends_its_own_observations_and_together_they_rebuild_h_f_exactly():
    from netfeat.selection.decentralized.knowledge import decode_feature, payload_bytes
    from netfeat.selection.decentralized.robot import _merge_observations

    p = _line_problem(2)
    q = p.with_features(p.features.with_probability(np.linspace(0.2, 1.0, p.m)))
    for prob in (p, q):
        kn = knowledge_from_problem(prob)
        by_f: dict = {}
        for k in kn:
            assert len(k.feature_position) == len(k.encodings)
            for f, e in zip(k.feature_position, k.encodings):
                assert "pairs" in e
                by_f.setdefault(int(f), []).append(e)
        assert sorted(by_f) == list(range(prob.m))
        for f, es in by_f.items():
            sup, B = decode_feature(_merge_observations(es))
            order = np.argsort(sup)
            np.testing.assert_array_equal(sup[order], prob.features.support(f))
            np.testing.assert_allclose(B[np.ix_(order, order)], prob.features.block_of(f), rtol=0,
                                       atol=1e-9 * np.abs(B).max())
            s = len(sup)
            assert sum(payload_bytes(e) for e in es) < 4 * s + 8 * s * (s + 1) // 2  # below the dense triangle


def test_one_bearing_alone_carries_no_information():
    from netfeat.selection.decentralized.knowledge import _feature_from_bearings

    b = np.array([[0.0, 0.6, 0.8]])
    _, B = _feature_from_bearings(np.array([0]), b, np.array([4.0]))
    np.testing.assert_allclose(B, 0, atol=1e-12)
    two = np.array([[0.0, 0.6, 0.8], [0.0, 0.6, 0.8]])  # parallel: the landmark is free along them
    _, B2 = _feature_from_bearings(np.array([0, 1]), two, np.array([1.0, 1.0]))
    v = np.concatenate([two[0], two[0]])
    np.testing.assert_allclose(B2 @ v, 0, atol=1e-12)
    np.testing.assert_allclose(B2 @ np.ones(6), 0, atol=1e-12)  # a common shift is invisible


def test_network_refuses_messages_out_of_range():
    p = _line_problem(3)
    kn = knowledge_from_problem(p)
    robots = [Robot(k, 1, "condition") for k in kn]
    net = MessageNetwork(robots)
    far = [b for b in range(len(kn)) if b != 0 and b not in robots[0].neighbours]
    assert far, "the scene must have a robot out of range of robot 0"
    robots[0].outbox = {far[0]: np.zeros(1)}
    with pytest.raises(RuntimeError, match="out of range"):
        net.deliver()


@pytest.mark.parametrize("outside", ["condition", pytest.param("marginal", marks=pytest.mark.slow)])
def test_robot_scores_depend_only_on_its_h_hop_neighbourhood(outside):
    """Poisoning everything a robot beyond h hops knows leaves robot i's local scores unchanged."""
    p = _line_problem(4, robots=8)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    h = 1
    i = 0
    far = [b for b in range(len(kn)) if D[i, b] > h or D[i, b] < 0]
    assert far
    ref = run_team(kn, p.m, 5, hops=h, rounds=0, outside=outside, rng=0)
    rng = np.random.default_rng(0)
    poisoned = []
    for b, k in enumerate(kn):
        if b in far:
            k = type(k)(**{**vars(k), "prior_blocks": {c: v * rng.uniform(2, 3) for c, v in k.prior_blocks.items()},
                           "encodings": [{**e, "weight": e["weight"] * 7.0} if "weight" in e else
                                         {**e, "upper": e["upper"] * 7.0} for e in k.encodings],
                           "sigma0": None if k.sigma0 is None else k.sigma0 * 0.5,
                           "links": {c: w * 3.0 for c, w in k.links.items()}})
        poisoned.append(k)
    new = run_team(poisoned, p.m, 5, hops=h, rounds=0, outside=outside, rng=0)
    own = ref.owner == i
    assert own.any()
    np.testing.assert_array_equal(new.t[own], ref.t[own])
    assert not np.array_equal(new.t[~own], ref.t[~own])  # the poison did reach the far robots


# -- accuracy of the approximations ----------------------------------------------------------------
@pytest.mark.parametrize("outside", ["condition", "marginal"])
@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow) for s in (1, 2)])
def test_whole_graph_neighbourhood_gives_the_central_scores(outside, seed):
    p = _line_problem(seed, robots=5)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    if np.any(D < 0):
        pytest.skip("disconnected link graph")
    team = run_team(kn, p.m, 4, hops=int(D.max()), rounds=400, outside=outside, rng=0)
    t, r = _central_t(p)
    np.testing.assert_allclose(team.t, t, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(team.scores, r, rtol=1e-6)
    np.testing.assert_allclose(team.scores, nf.leverage_scores(p).r, rtol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_marginal_mode_is_conservative(seed):
    """Outside = marginal: Sigma_i >= Sigma_SS, so t_f^loc >= t_f for every support inside S."""
    p = _line_problem(seed, robots=7)
    kn = knowledge_from_problem(p)
    team = run_team(kn, p.m, 4, hops=1, rounds=0, outside="marginal", rng=0)
    t, _ = _central_t(p)
    N = len(kn)
    D = _hop_distances(kn)
    checked = 0
    for f in range(p.m):
        robots_seen = np.unique((p.features.support(f) // 3) % N)
        o = team.owner[f]
        if np.all((D[o, robots_seen] >= 0) & (D[o, robots_seen] <= 1)):
            assert team.t[f] >= t[f] * (1 - 1e-9) - 1e-12
            checked += 1
    assert checked >= 5
    # and strictly larger somewhere: the truncation is not vacuous
    assert np.any(team.t > t * (1 + 1e-6))


@pytest.mark.slow  # the fast tier's longest (issue 31: under 60 s idle); the full suite runs it
@pytest.mark.parametrize("outside", ["condition", "marginal"])
def test_error_falls_with_hops(outside):
    errs = {h: [] for h in (1, 2, 3)}
    for seed in range(4):
        p = _line_problem(seed, robots=9, horizon=2, landmarks=200)
        kn = knowledge_from_problem(p)
        _, r = _central_t(p)
        for h in errs:
            team = run_team(kn, p.m, 4, hops=h, rounds=300, outside=outside, rng=0)
            errs[h].append(np.median(np.abs(team.scores - r) / r))
    med = {h: np.median(v) for h, v in errs.items()}
    assert med[1] > med[2] > med[3]
    assert med[3] < 0.5 * med[1]


@pytest.mark.slow
def test_consensus_error_falls_geometrically_with_rounds():
    p = _line_problem(5, robots=8)
    kn = knowledge_from_problem(p)
    exact = run_team(kn, p.m, 4, hops=2, rounds=2000, rng=0, budget_rule="share")
    err = {}
    for R in (0, 5, 20, 80):
        team = run_team(kn, p.m, 4, hops=2, rounds=R, rng=0, budget_rule="share")
        np.testing.assert_array_equal(team.t, exact.t)  # rounds touch only the shared term
        err[R] = np.max(np.abs(team.shared - exact.shared)) / abs(exact.shared[0])
    assert np.ptp(exact.shared) < 1e-10 * abs(exact.shared[0])  # converged: every robot agrees
    assert err[0] > err[5] > err[20] > err[80]
    assert err[80] < 1e-3


# -- the budget and the draws --------------------------------------------------------------------------
@pytest.mark.slow
def test_share_rule_quotas_sum_to_budget_and_picks_are_budget_in_expectation():
    p = _line_problem(6, robots=6)
    kn = knowledge_from_problem(p)
    k = 7
    sizes = []
    for seed in range(300):
        team = run_team(kn, p.m, k, hops=2, rng=seed, budget_rule="share")
        assert len(np.unique(team.selected)) == len(team.selected)
        for i in range(len(kn)):
            assert np.all(team.owner[team.selected[team.owner[team.selected] == i]] == i)
        sizes.append(len(team.selected))
    np.testing.assert_allclose(team.quota.sum(), k, rtol=1e-8)
    sizes = np.array(sizes)
    se = sizes.std(ddof=1) / np.sqrt(len(sizes))
    assert abs(sizes.mean() - k) < 4 * se + 1e-9
    assert sizes.std() < 2.0


def test_keys_give_the_race_within_each_robot_and_are_deterministic():
    p = _line_problem(7, robots=6)
    keys = np.random.default_rng(1).exponential(size=p.m)
    a = DecentralizedLeverage(hops=2).select(p, 6, rng=3, keys=keys)
    b = DecentralizedLeverage(hops=2).select(p, 6, rng=3, keys=keys)
    np.testing.assert_array_equal(a.selected, b.selected)
    team = a.team
    for i in np.unique(team.owner[a.selected]):
        mine = np.flatnonzero(team.owner == i)
        race = keys[mine] / team.scores[mine]
        chosen = a.selected[team.owner[a.selected] == i]
        np.testing.assert_array_equal(np.sort(chosen), np.sort(mine[np.argsort(race)[:len(chosen)]]))


# -- messages --------------------------------------------------------------------------------------------
def test_consensus_messages_are_counted_exactly():
    p = _line_problem(8, robots=6)
    kn = knowledge_from_problem(p)
    a = run_team(kn, p.m, 4, hops=2, rounds=0, rng=0)
    b = run_team(kn, p.m, 4, hops=2, rounds=10, rng=0)
    deg = np.array([len(k.neighbours) for k in kn])
    np.testing.assert_array_equal(b.messages_sent - a.messages_sent, 10 * deg)
    np.testing.assert_array_equal(b.bytes_sent - a.bytes_sent, 10 * deg * 16)  # (c_i, T_i): two float64
    assert b.rounds - a.rounds == 10 and b.phase_rounds["consensus"] == 10
    assert a.phase_rounds["discovery"] == 2 * 2 - 1 and a.phase_rounds["data"] == 2
    assert a.rounds == sum(a.phase_rounds.values())
    np.testing.assert_array_equal(sum(a.phase_bytes.values()), a.bytes_sent)


def test_bytes_per_robot_match_a_hand_count_and_central_relays_along_shortest_paths():
    """hops = 1, no consensus: robot i sends its neighbour list (id + d_i ids) and its package to each of
    its d_i neighbours; the central method relays every package hop by hop to the centre."""
    from netfeat.selection.decentralized import payload_bytes

    p = _line_problem(9, robots=6)
    kn = knowledge_from_problem(p)
    team = run_team(kn, p.m, 4, hops=1, rounds=0, rng=0)
    robots = [Robot(k, 1, "condition") for k in kn]
    for r in robots:
        r.send_discovery()
    MessageNetwork(robots).deliver()
    for r in robots:
        r.read_discovery()
    for i, (k, r) in enumerate(zip(kn, robots)):
        d = len(k.neighbours)
        pkg = r._own_package()
        assert team.phase_bytes["discovery"][i] + team.phase_bytes["data"][i] == d * (4 + 4 * d + payload_bytes(pkg))
    D = _hop_distances(kn)
    if np.any(D < 0):
        pytest.skip("disconnected link graph")
    centre = int(np.argmin(D.sum(axis=1)))
    full = []
    for k in kn:
        r = Robot(k, len(kn), "condition")  # 2h covers everyone: the package holds every prior block
        r._graph = {b: tuple(int(x) for x in kn[b].neighbours) for b in range(len(kn))}
        full.append(payload_bytes(r._own_package()))
    c = central_message_cost(kn, 4)
    expect = (np.dot(full, D[centre]) + len(kn) * 4 * 4) / len(kn)
    assert c["bytes_per_robot"] == pytest.approx(expect, rel=1e-12)
    assert c["rounds"] == 2 * D[centre].max()


# -- interfaces ------------------------------------------------------------------------------------------
def test_registry_and_cli_json_messages(tmp_path, capsys):
    from netfeat.cli import main

    assert isinstance(nf.get_selector("decentralized-leverage", hops=3), DecentralizedLeverage)
    f = tmp_path / "p.npz"
    assert main(["problem", "random", "--robots", "5", "--horizon", "3", "--landmarks", "80", "--comm-range", "2.5",
                 "-o", str(f)]) == 0
    capsys.readouterr()
    assert main(["select", str(f), "--method", "decentralized-leverage", "--hops", "1", "--budget", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["messages"]) == {"bytes_per_robot", "messages_per_robot", "rounds"}
    assert len(out["selected"]) == 4 and out["messages"]["bytes_per_robot"] > 0
    again = DecentralizedLeverage(hops=1).select(nf.load_problem(f), 4)
    assert out["messages"]["rounds"] == again.messages["rounds"] == again.team.rounds > 1 + 1
    assert out["params"]["hops"] == 1
    assert main(["select", str(f), "--method", "leverage", "--hops", "1", "--budget", "4"]) == 2
    assert "--hops" in capsys.readouterr().err


@pytest.mark.slow
def test_case_study_runs_decentralized_with_finite_range():
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.simulation import simulate

    sc = PaperScenario(robots=4, horizon=4, steps=4, landmarks=80, budget=4, method="decentralized-leverage",
                       comm_range=2.5, hops=1)
    res = simulate(sc)
    assert np.all(np.isfinite(res.theta)) and len(res.selected) == 4
    assert sum(len(s) for s in res.selected) > 0


# -- figures-of-merit harness and its figure ----------------------------------------------------------
@pytest.mark.slow
def test_score_errors_vanish_when_hops_cover_the_team():
    from netfeat.experiments.casestudy.decentralized import score_errors
    from netfeat.scenarios.paper import PaperScenario

    sc = PaperScenario(robots=6, horizon=3, steps=3, landmarks=120, budget=3, comm_range=1.5, method="leverage")
    e = score_errors(sc, seeds=[0], times=[0, 2], hops=(1, 5), rounds=1500)
    assert e.hops == [1, 5] and e.problems == 2
    assert e.median_t[1] < 1e-8 and e.median[1] < 1e-6
    assert e.median_t[0] > 1e-4  # one hop is a real truncation here


def test_report_lines_and_figure_show_the_numbers():
    from netfeat._aggregate import messages_summary
    from netfeat.experiments.casestudy.markdown import decentral_markdown
    from netfeat.experiments.casestudy.merit import MessageCosts, ScoreErrors
    from netfeat.plotting.decentralized import decentral_figure
    from netfeat.stats import Interval

    errors = ScoreErrors(hops=[1, 2, 3], median=[0.03, 0.01, 0.005], p90=[0.1, 0.05, 0.02],
                         median_t=[0.02, 0.004, 0.0001], problems=5, rounds=50, outside="condition")
    costs = MessageCosts(robots=[10, 30, 100], decentralized=[1e5, 1.1e5, 1.15e5], central=[1e5, 3e5, 1e6],
                         candidates_per_robot=[5.0, 5.0, 5.0], degree=[3.0, 3.5, 3.5], comm_range=2.5, hops=2,
                         horizon=5, centre_in=[1e6, 1e7, 1e8], messages=[4.0, 4.0, 4.0])
    assert ScoreErrors.from_dict(errors.to_dict()) == errors and MessageCosts.from_dict(costs.to_dict()) == costs
    assert list(errors.to_dict()) == ["hops", "median", "p90", "median_t", "problems", "rounds", "outside"]
    ci = Interval(10, 1.0, 0.14, 0.9, 1.1)
    acc = {"decentralized-leverage": {"mean_theta": Interval(10, 1.03, 0.14, 0.93, 1.13), "mean_psi": ci,
                                      "selected_per_step": 9.8,
                                      "messages": {"bytes_per_robot": 1e5}},
           "leverage": {"mean_theta": ci, "mean_psi": ci, "selected_per_step": 10.0, "messages": None}}
    text = "\n".join(decentral_markdown(errors, acc, costs))
    assert "| 2 | 0.0100 | 0.0500 | 0.0040 |" in text
    assert "| decentralized-leverage | 1.0300 [0.9300, 1.1300] | 1.000 [0.900, 1.100] | 9.80 | 1e+05 |" in text
    assert "+3.0% (met)" in text and "decentralized +4.5% (met); central +233.3%" in text
    fig = decentral_figure(errors, costs)
    a, b = fig.axes
    np.testing.assert_allclose(a.lines[0].get_ydata(), errors.median)
    np.testing.assert_allclose(b.lines[1].get_ydata(), costs.central)
    assert messages_summary([]) is None
    assert messages_summary([{"bytes_per_robot": 2.0, "messages_per_robot": 4.0, "rounds": 6},
                             {"bytes_per_robot": 4.0, "messages_per_robot": 6.0, "rounds": 6}]) == \
        {"bytes_per_robot": 3.0, "messages_per_robot": 5.0, "rounds": 6.0}


# -- integration in `netfeat run` (summary.json messages, the report's figure) ---------------------------
@pytest.mark.slow
def test_run_summary_has_the_trials_messages_and_the_report_its_figure(tmp_path):
    import dataclasses

    from netfeat.experiments.casestudy.config import load_config
    from netfeat.experiments.casestudy.results import GroupSummary, RunSummary
    from netfeat.experiments.casestudy.run import run_case_study, write_run

    base = load_config(None, quick=True)
    sc = base.scenario.replace(robots=4, horizon=3, steps=4, landmarks=80, budget=4, comm_range=2.5, hops=1)
    cfg = dataclasses.replace(base, scenario=sc, seeds=2, workers=1, betas=(1.0,), planned_every=0,
                              methods=("leverage", "decentralized-leverage"))
    run = write_run(run_case_study(cfg), tmp_path / "out")
    d = json.loads((run.folder / "summary.json").read_text())
    assert "messages" not in d["by_method"]["leverage"] and "messages" not in d["by_beta"]["1"]
    got = d["by_method"]["decentralized-leverage"]["messages"]
    # independently: the same two trials simulated by hand, every step's counts averaged
    from netfeat.simulation import simulate

    steps = [s for k in range(2) for s in simulate(sc.replace(method="decentralized-leverage", beta=1.0,
                                                               seed=sc.seed + k)).messages]
    assert len(steps) == 2 * sc.steps
    for key in ("bytes_per_robot", "messages_per_robot", "rounds"):
        assert got[key] == pytest.approx(np.mean([s[key] for s in steps]), rel=1e-12)
    assert got["rounds"] > 1 + 1 and got["bytes_per_robot"] > 0
    g = run.summary.by_method["decentralized-leverage"]
    assert GroupSummary.from_dict(g.to_dict()) == g and RunSummary.from_json(run.summary.to_json()) == run.summary
    report = (run.folder / "report.md").read_text()
    assert "## Decentralized selection (`decentralized-leverage`)" in report and "decentral.png" in report
    assert f"each robot sent {got['bytes_per_robot']:.4g} bytes" in report
    assert "| 1 |" in report and "| 16 |" in report  # the hops table and the bytes-against-N table
    assert (run.folder / "decentral.png").stat().st_size > 1000 and (run.folder / "decentral.pdf").exists()


def test_example_decentral_config_loads():
    from pathlib import Path

    from netfeat.experiments.casestudy.config import load_config

    cfg = load_config(Path(__file__).parents[1] / "examples" / "decentral.toml")
    assert "decentralized-leverage" in cfg.methods and {"leverage", "greedy", "uniform"} <= set(cfg.methods)
    assert cfg.scenario.comm_range == 2.5 and cfg.scenario.hops == 2


def test_case_study_passes_the_trial_seed_to_the_decentralized_selector(monkeypatch):
    """The selector holds its draws for the run: every step's ``rng`` is the trial seed itself."""
    from netfeat.simulation import simulate

    assert DecentralizedLeverage.holds_draws_for_run is True
    seen = []
    original = DecentralizedLeverage.select

    def spy(self, problem, budget=None, rng=None, keys=None):
        seen.append(rng)
        return original(self, problem, budget, rng=rng, keys=keys)

    monkeypatch.setattr(DecentralizedLeverage, "select", spy)
    sc = PaperScenario(robots=4, horizon=3, steps=3, landmarks=80, budget=4, method="decentralized-leverage",
                       comm_range=2.5, hops=1, seed=17)
    simulate(sc)
    assert len(seen) == 3 and all(type(r) is int and r == 17 for r in seen)


# -- exactly k picks, and the central picks where the scores are central ---------------------------------
def _race_brute_force(scores, keys, k):
    """The k smallest key_f / max(r_f, 0) by (race, position), from the scores alone (central rule)."""
    p = np.maximum(scores, 0.0)
    with np.errstate(divide="ignore"):
        race = np.where(p > 0, keys / np.where(p > 0, p, 1.0), np.inf)
    order = np.lexsort((np.arange(len(race)), race))[:k]
    return order[np.isfinite(race[order])]


@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3, 4, 5)])
def test_exact_rule_picks_k_at_every_budget_the_teams_k_smallest_races(seed):
    p = _line_problem(seed, robots=7, comm_range=2.5)
    kn = knowledge_from_problem(p)
    connected = not np.any(_hop_distances(kn) < 0)
    keys = np.random.default_rng(seed).exponential(size=p.m)
    for k in (1, 3, 10, 25):
        for hops in (1, 2):
            team = run_team(kn, p.m, k, hops=hops, rng=seed, keys=keys)
            assert len(np.unique(team.selected)) == len(team.selected)
            if connected:
                assert len(team.selected) == k and np.all(team.component_budget == k)
                # with the robots' own local scores, the k smallest races of the team, in race order
                np.testing.assert_array_equal(team.selected, _race_brute_force(team.scores, keys, k))
            else:
                assert len(team.selected) <= k


@pytest.mark.slow  # the fast tier's longest (issue 31: under 60 s idle); the full suite runs it
def test_exact_rule_without_keys_picks_k_and_follows_algorithm_1_in_distribution():
    """Own Exp(1) keys per robot: the race is successive sampling, so the chance that f is the first
    pick is pi_f; checked against the scores over seeded repeats (binomial 4-sigma bands)."""
    p = _line_problem(11, robots=5, landmarks=60)
    kn = knowledge_from_problem(p)
    reps = 500
    first = np.zeros(p.m)
    for seed in range(reps):
        team = run_team(kn, p.m, 4, hops=1, rng=seed)
        assert len(team.selected) == 4
        first[team.selected[0]] += 1
    pi = np.maximum(team.scores, 0) / np.maximum(team.scores, 0).sum()
    band = 4 * np.sqrt(reps * pi * (1 - pi)) + 1
    assert np.all(np.abs(first - reps * pi) <= band)
    assert np.corrcoef(first, pi)[0, 1] > 0.8


@pytest.mark.parametrize("seed", [0] + [pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3)])
def test_hops_at_least_diameter_give_exactly_the_central_picks(seed):
    from netfeat.selection import LeverageSampler

    p = _line_problem(seed, robots=6, comm_range=2.5, landmarks=140)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    if np.any(D < 0):
        pytest.skip("disconnected link graph")
    keys = np.random.default_rng(100 + seed).exponential(size=p.m)
    for k in (1, 5, 12):
        d = DecentralizedLeverage(hops=int(D.max())).select(p, k, rng=seed, keys=keys)
        c = LeverageSampler().select(p, k, keys=keys)
        np.testing.assert_array_equal(d.selected, c.selected)
        np.testing.assert_allclose(d.scores, c.scores, rtol=1e-9)
    # with a truncated neighbourhood the picks are still k but may differ: the test is not vacuous
    assert len(DecentralizedLeverage(hops=1).select(p, 12, keys=keys).selected) == 12


def test_disconnected_team_takes_each_components_floor_share():
    p = _line_problem(3, robots=8, comm_range=1.2)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    assert np.any(D < 0), "the scene must split the team"
    comp = [frozenset(np.flatnonzero(D[i] >= 0)) for i in range(len(kn))]
    team = run_team(kn, p.m, 10, hops=2, rng=0, keys=np.ones(p.m))
    for i, c in enumerate(comp):
        assert team.component_budget[i] == (10 * len(c)) // len(kn)
    for c in set(comp):
        took = np.unique(np.concatenate([team.robot_picks[i] for i in c]))
        assert len(took) == (10 * len(c)) // len(kn)  # enough usable candidates in each part here
    assert len(team.selected) <= 10


# -- sparse problems and p_f = 0 ---------------------------------------------------------------------------
def test_sparse_problem_gives_the_same_knowledge_and_picks_as_the_dense_one():
    scene = random_scene(6, 3, 120, rng=4, comm_range=2.5)
    dense, sparse = scene.build_problem(sparse=False), scene.build_problem(sparse=True)
    assert sparse.is_sparse and not dense.is_sparse
    a, b = knowledge_from_problem(dense), knowledge_from_problem(sparse)
    for x, y in zip(a, b):
        assert set(x.prior_blocks) == set(y.prior_blocks) and set(x.links) == set(y.links)
        for c in x.prior_blocks:
            np.testing.assert_allclose(x.prior_blocks[c], y.prior_blocks[c], rtol=0, atol=1e-12)
            rows = (3 * (6 * np.arange(4)[:, None] + x.robot) + np.arange(3)).ravel()
            cols = (3 * (6 * np.arange(4)[:, None] + c) + np.arange(3)).ravel()
            np.testing.assert_array_equal(x.prior_blocks[c], dense.prior[np.ix_(rows, cols)])
        for c in x.links:
            np.testing.assert_allclose(x.links[c], y.links[c], rtol=1e-12)
        np.testing.assert_array_equal(x.neighbours, y.neighbours)
    keys = np.random.default_rng(0).exponential(size=dense.m)
    np.testing.assert_array_equal(DecentralizedLeverage().select(dense, 8, keys=keys).selected,
                                  DecentralizedLeverage().select(sparse, 8, keys=keys).selected)


@pytest.mark.slow  # the fast tier's longest (issue 31: under 60 s idle); the full suite runs it
def test_sparse_problem_above_2000_states_matches_the_central_picks():
    from netfeat.selection import LeverageSampler

    p = random_scene(3, 223, 160, rng=2, comm_range=2.5).build_problem()
    assert p.is_sparse and p.n >= 2000
    keys = np.random.default_rng(5).exponential(size=p.m)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    assert not np.any(D < 0)
    d = DecentralizedLeverage(hops=int(D.max())).select(p, 10, keys=keys)
    c = LeverageSampler().select(p, 10, keys=keys)
    np.testing.assert_array_equal(d.selected, c.selected)
    np.testing.assert_allclose(d.scores, c.scores, rtol=1e-9)


def test_candidates_with_zero_survival_probability_are_never_picked_and_scores_match_central():
    from netfeat.selection import LeverageSampler

    p = _line_problem(5, robots=5, comm_range=np.inf, landmarks=90)
    w = np.linspace(0.3, 1.0, p.m)
    zero = np.arange(0, p.m, 4)
    w[zero] = 0.0
    q = p.with_features(p.features.with_probability(w))
    keys = np.random.default_rng(2).exponential(size=q.m)
    usable = q.m - len(zero)
    for k in (3, usable):
        d = DecentralizedLeverage(hops=1).select(q, k, keys=keys)  # fully linked: one hop is the diameter
        c = LeverageSampler().select(q, k, keys=keys)
        np.testing.assert_array_equal(d.selected, c.selected)
        assert len(d.selected) == k and not np.isin(d.selected, zero).any()
        np.testing.assert_allclose(d.scores, c.scores, rtol=1e-9, atol=1e-12)
    assert np.all(d.scores[zero] == 0)
    # the share rule and Algorithm 1 draws also run with p_f = 0
    s = DecentralizedLeverage(budget_rule="share").select(q, 5, rng=0)
    assert not np.isin(s.selected, zero).any()
    one = np.zeros(q.m)
    one[7] = 1.0
    only = p.with_features(p.features.with_probability(one))
    assert DecentralizedLeverage().select(only, 1, rng=0).selected.tolist() == [7]


@pytest.mark.slow
def test_case_study_at_70_robots_runs_decentralized_on_its_sparse_problems():
    from netfeat.simulation import simulate

    sc = PaperScenario(robots=70, horizon=9, steps=2, method="decentralized-leverage", comm_range=2.5, hops=2)
    assert 3 * sc.robots * (sc.horizon + 1) >= 2000  # the planner's problems are sparse
    res = simulate(sc)
    assert [len(s) for s in res.selected] == [sc.budget, sc.budget] and np.all(np.isfinite(res.theta))


@pytest.mark.slow
def test_cli_select_on_a_100_robot_sparse_file_returns_exactly_k(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "big.npz"
    cmd = [sys.executable, "-m", "netfeat"]
    subprocess.run(cmd + ["problem", "random", "--robots", "100", "--horizon", "10", "--landmarks", "1000",
                          "--comm-range", "2.5", "-o", str(f)], check=True, capture_output=True)
    out = subprocess.run(cmd + ["select", str(f), "--method", "decentralized-leverage", "--budget", "30", "--json"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert len(d["selected"]) == len(set(d["selected"])) == 30
    assert d["messages"]["bytes_per_robot"] > 0 and d["messages"]["rounds"] > 0


@pytest.mark.parametrize("hops", [1, 2, 3])
def test_each_package_reaches_every_robot_within_h_hops_exactly_once(hops):
    """Data-phase bytes are sum over robots a of (|N_h(a)| - 1) packages of a: no copy is sent twice."""
    from netfeat.selection.decentralized import payload_bytes

    p = _line_problem(12, robots=9, comm_range=2.5)
    kn = knowledge_from_problem(p)
    D = _hop_distances(kn)
    team = run_team(kn, p.m, 4, hops=hops, rng=0)
    robots = [Robot(k, hops, "condition") for k in kn]
    net = MessageNetwork(robots)
    for _ in range(2 * hops - 1):
        for r in robots:
            r.send_discovery()
        net.deliver()
        for r in robots:
            r.read_discovery()
    sizes = np.array([payload_bytes(r._own_package()) for r in robots])
    reach = ((D >= 1) & (D <= hops)).sum(axis=1)
    assert team.phase_bytes["data"].sum() == int(np.dot(sizes, reach))
    assert np.all(team.neighbourhood_size == reach + 1)


def test_prior_blocks_travel_as_kron_factors_when_isotropic_and_as_triplets_otherwise():
    from netfeat.selection.decentralized.knowledge import decode_block, encode_block, payload_bytes

    rng = np.random.default_rng(0)
    K = 4
    C = rng.normal(size=(K, K)) * (rng.random((K, K)) < 0.5)
    iso = np.kron(C, np.eye(3))
    other = iso.copy()
    other[1, 2] = 0.5  # no longer C (x) I_3
    for blk, tag in ((iso, "kron"), (other, None)):
        enc = encode_block(blk)
        assert isinstance(enc[0], str) == (tag == "kron")
        r, c, v = decode_block(enc)
        back = np.zeros_like(blk)
        back[r, c] = v
        np.testing.assert_array_equal(back, blk)
    assert payload_bytes(encode_block(iso)) * 2.9 < payload_bytes(encode_block(other))


def test_hop_distances_are_breadth_first_depths_up_to_the_limit():
    from netfeat.selection.decentralized.tree import hop_distances

    graph = {0: (1,), 1: (0, 2, 3), 2: (1, 3), 3: (1, 2, 5), 4: (), 5: (3,)}  # 4 alone
    assert hop_distances(graph, 0) == {0: 0, 1: 1, 2: 2, 3: 2, 5: 3}
    assert hop_distances(graph, 0, limit=2) == {0: 0, 1: 1, 2: 2, 3: 2}
    assert hop_distances(graph, 4) == {4: 0}


@pytest.mark.slow
def test_team_accuracy_and_paired_ratios_state_the_intervals_of_netfeat_stats():
    from netfeat.experiments.casestudy.decentralized import paired_ratios, team_accuracy
    from netfeat.simulation import simulate
    from netfeat.stats import mean_interval, paired_ratio

    sc = PaperScenario(robots=4, horizon=3, steps=4, landmarks=80, budget=4, comm_range=2.5, hops=1)
    acc = team_accuracy(sc, ["leverage", "uniform"], [0, 1, 2])
    theta = {m: [float(np.mean(simulate(sc.replace(method=m, seed=s)).theta)) for s in (0, 1, 2)]
             for m in ("leverage", "uniform")}
    assert acc["leverage"]["mean_theta"] == mean_interval(theta["leverage"])
    pr = paired_ratios(sc, [0, 1, 2], hops=(1,), baselines=("uniform",), known=acc["uniform"]["trials"])
    dec = [float(np.mean(simulate(sc.replace(method="decentralized-leverage", seed=s)).theta)) for s in (0, 1, 2)]
    iv = paired_ratio(dec, theta["uniform"])
    assert pr["ratios"]["h=1"]["uniform"]["theta"] == iv


def test_the_exact_shared_term_goes_in_proportion_to_the_survival_probabilities():
    """With hops covering the team the local t_f are exact, so r_f - t_f is the shared term itself: in
    proportion to p_f (1 / m of it only when every p_f is equal)."""
    from netfeat.experiments.casestudy.decentralized import local_score_errors
    from netfeat.scores import leverage_scores

    p = _line_problem(2)
    q = p.with_features(p.features.with_probability(np.linspace(0.2, 1.0, p.m)))
    for prob in (p, q):
        r = leverage_scores(prob).r
        e, e_t = local_score_errors(prob, r, knowledge_from_problem(prob), hops=prob.m + 5)
        assert e.max() < 1e-9 and e_t.max() < 1e-9
    r = leverage_scores(q).r  # spread by 1 / m instead, the shared term is far off with unequal p_f
    t = run_team(knowledge_from_problem(q), q.m, 1, hops=q.m + 5, rng=0).t
    assert np.max(np.abs((q.n - t.sum()) / q.m + t - r) / r) > 1e-2

"""The core command line (problem random, scores, select) through subprocess."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import netfeat as nf
from netfeat.io import SCENE_KEYS
from reference import bf_certificate, bf_logdet, bf_scores, bf_spectral, bf_trace_inverse, dense_blocks

# Every test runs the netfeat command in a subprocess.
pytestmark = pytest.mark.slow


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "netfeat", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


def assert_clean_failure(res, match: str):
    """Exit status 2, one line on stderr that names the problem, no traceback."""
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout
    lines = res.stderr.splitlines()
    assert len(lines) == 1, res.stderr
    assert match in lines[0], lines[0]


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "random.npz"
    res = run("problem", "random", "--robots", 3, "--horizon", 3, "--landmarks", 40, "--seed", 4, "-o", path)
    assert res.returncode == 0, res.stderr
    assert f"wrote {path}" in res.stdout
    return path


def test_problem_random_writes_a_loadable_scene_file(problem_file):
    p = nf.load_problem(problem_file)
    assert p.n == 3 * 3 * 4 and p.m > 3
    assert set(SCENE_KEYS) - {"dynamics", "network"} <= set(p.scene)
    assert p.dynamics is not None and p.network is not None
    assert p.scene["positions"].shape == (4, 3, 3)
    assert p.scene["landmarks"].shape == (p.m, 3)
    # the file is the library's random problem for that seed
    q = nf.random_scene(3, 3, 40, rng=4, max_range=8.0).build_problem()
    np.testing.assert_array_equal(p.prior, q.prior)
    np.testing.assert_array_equal(p.features.block, q.features.block)
    assert os.listdir(problem_file.parent) == [problem_file.name]


def test_scores_json(problem_file):
    res = run("scores", problem_file, "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert set(out) == {"scores", "pi", "solver", "sketch_size"}  # solver keys: issue 12
    p = nf.load_problem(problem_file)
    r, pi = np.array(out["scores"]), np.array(out["pi"])
    assert len(r) == len(pi) == p.m
    assert abs(r.sum() - p.n) <= 1e-9 * p.n
    np.testing.assert_allclose(pi, r / p.n, rtol=1e-12)
    np.testing.assert_allclose(r, bf_scores(p.prior, dense_blocks(p.features)), rtol=1e-9)


def test_scores_table(problem_file):
    res = run("scores", problem_file)
    assert res.returncode == 0
    p = nf.load_problem(problem_file)
    assert f"n = {p.n}, m = {p.m}" in res.stdout
    assert len(res.stdout.strip().splitlines()) == p.m + 2


@pytest.mark.parametrize("method,extra", [("greedy", ["--measure", "trace"]), ("lazy-greedy", []),
                                          ("leverage", ["--seed", 3]), ("stochastic-greedy", ["--seed", 1])])
def test_select_json(problem_file, method, extra):
    res = run("select", problem_file, "--method", method, "--budget", 4, "--json", *extra)
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert {"selected", "measures", "certificate"} <= set(out)
    assert set(out["measures"]) == {"logdet", "trace_inverse", "spectral"}
    p = nf.load_problem(problem_file)
    sel = out["selected"]
    assert len(sel) == len(set(sel)) == 4 and all(0 <= f < p.m for f in sel)
    # same picks as the library with the same parameters and seed
    params = {"measure": "trace"} if method == "greedy" else {}
    seed = int(extra[1]) if "--seed" in extra else 0
    assert sel == nf.select(p, method, budget=4, rng=seed, **params).selected.tolist()
    Hfs = dense_blocks(p.features)
    HP = p.prior + sum(Hfs[f] for f in sel)
    m = out["measures"]
    assert m["logdet"] == pytest.approx(bf_logdet(HP), rel=1e-10)
    assert m["trace_inverse"] == pytest.approx(bf_trace_inverse(HP), rel=1e-9)
    assert m["spectral"] == pytest.approx(bf_spectral(HP), rel=1e-9)
    assert out["certificate"] == pytest.approx(bf_certificate(p.prior + sum(Hfs), HP), rel=1e-8)


def test_select_text(problem_file):
    res = run("select", problem_file, "--method", "uniform", "--budget", 2, "--draws", 50)
    assert res.returncode == 0, res.stderr
    assert "certificate" in res.stdout and "logdet" in res.stdout


def test_bad_inputs_exit_2_with_one_line(tmp_path, problem_file):
    m = nf.load_problem(problem_file).m
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    cases = [
        (["scores", tmp_path / "missing.npz"], "does not exist"),
        (["scores", text], "is not a netfeat-problem-v1 file"),
        (["select", problem_file, "--method", "greedy", "--budget", 0], "'budget' must be an int in the range"),
        (["select", problem_file, "--method", "greedy", "--budget", m + 1], f"[1, {m}]"),
        (["select", problem_file, "--method", "best", "--budget", 2], "invalid choice: 'best'"),
        (["select", problem_file, "--method", "greedy", "--budget", 2, "--measure", "det"], "invalid choice: 'det'"),
        (["select", problem_file, "--method", "lazy-greedy", "--budget", 2, "--measure", "trace"], "submodular"),
        (["select", problem_file, "--method", "greedy", "--budget", 2, "--draws", 5], "--draws applies to leverage, uniform, not to 'greedy'"),
        (["select", problem_file, "--method", "leverage", "--budget", 2, "--seed", -1], "seed must be a non-negative"),
        (["select", problem_file, "--method", "leverage", "--budget", 2, "--epsilon", 0.2],
         "--epsilon applies to stochastic-greedy, not to 'leverage'"),
        (["select", problem_file, "--method", "greedy", "--budget", 2, "--reweight"], "--reweight applies to leverage"),
        (["select", problem_file, "--method", "greedy", "--budget", "two"], "invalid int value: 'two'"),
        (["problem", "random", "--robots", 0, "-o", tmp_path / "x.npz"], "'robots' parameter must be an int"),
    ]
    for args, match in cases:
        assert_clean_failure(run(*args), match)
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"]


def test_failed_write_leaves_nothing_behind(tmp_path, problem_file):
    missing = tmp_path / "no" / "such" / "folder"
    res = run("problem", "random", "--robots", 2, "--horizon", 2, "--landmarks", 10, "-o", missing / "p.npz")
    assert_clean_failure(res, "does not exist")
    assert not (tmp_path / "no").exists()
    assert os.listdir(tmp_path) == []
    # an existing file survives a command that fails before writing
    target = tmp_path / "keep.npz"
    target.write_bytes(problem_file.read_bytes())
    res = run("problem", "random", "--robots", 2, "--horizon", 0, "-o", target)
    assert_clean_failure(res, "'horizon' parameter must be an int in the range [1, inf)")
    assert target.read_bytes() == problem_file.read_bytes()
    assert os.listdir(tmp_path) == ["keep.npz"]

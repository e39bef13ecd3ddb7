"""TUM trajectories: evo reads netfeat's files and its APE equals netfeat's own position RMSE."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from netfeat.errors import InputError
from netfeat.io.trajectories import write_tum
from netfeat.simulation.trajectories import (
    position_rmse,
    trajectory_filename,
    write_team_trajectories,
)


def _noisy_team(rng: np.random.Generator, T: int = 40, N: int = 3):
    """A smooth synthetic team trajectory (T, N, 3) and two noisy estimates of it."""
    k = np.arange(T)[:, None]
    truth = np.stack(
        [0.3 * k + np.arange(N), np.sin(k / 5.0) + 2.0 * np.arange(N), 0.1 * np.cos(k / 7.0) + 0 * np.arange(N)],
        axis=-1,
    )
    est = {
        "leverage": truth + rng.normal(0, 0.05, truth.shape),
        "uniform": truth + rng.normal(0, 0.2, truth.shape) + np.array([0.1, 0.0, -0.05]),  # with a bias
    }
    return 0.1 * np.arange(T) + 1.7e9, truth, est  # Unix-like stamps: large values must survive too


def test_file_layout_and_exact_round_trip(tmp_path, rng):
    t, truth, est = _noisy_team(rng)
    paths = write_team_trajectories(tmp_path / "traj", t, truth, est)
    assert set(paths) == {"leverage", "leverage_truth", "uniform", "uniform_truth"}
    assert not list((tmp_path / "traj").glob("truth_*"))  # no shared truth file
    assert [p.name for p in paths["leverage"]] == [f"leverage_robot0{i}.txt" for i in range(3)]
    rows = np.loadtxt(paths["uniform"][2])
    assert rows.shape == (len(t), 8)
    np.testing.assert_array_equal(rows[:, 0], t)  # bit-exact: repr round-trips float64
    np.testing.assert_array_equal(rows[:, 1:4], est["uniform"][:, 2])
    np.testing.assert_array_equal(rows[:, 4:], np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1)))
    assert not list((tmp_path / "traj").glob(".*.tmp"))  # atomic writes leave no temporaries


def test_each_method_is_written_beside_its_own_truth(tmp_path, rng):
    """Two methods whose truths differ (a closed loop): each truth file holds its own method's truth."""
    t, truth, est = _noisy_team(rng)
    truths = {"leverage": truth, "uniform": truth + np.array([0.5, -0.25, 0.0])}
    paths = write_team_trajectories(tmp_path, t, truths, est)
    for method in ("leverage", "uniform"):
        assert [p.name for p in paths[f"{method}_truth"]] == [f"{method}_truth_robot0{i}.txt" for i in range(3)]
        for i in range(3):
            np.testing.assert_array_equal(np.loadtxt(paths[f"{method}_truth"][i])[:, 1:4], truths[method][:, i])
    assert not np.array_equal(np.loadtxt(paths["leverage_truth"][0]), np.loadtxt(paths["uniform_truth"][0]))
    with pytest.raises(InputError, match="No truth for method 'uniform'"):
        write_team_trajectories(tmp_path / "x", t, {"leverage": truth}, est)


@pytest.mark.slow
def test_run_writes_every_method_with_its_truth(tmp_path):
    """The case-study writer pairs every method's estimate with the truth of that method's trial."""
    from netfeat.experiments.casestudy.config import RunConfig
    from netfeat.experiments.casestudy.report import _trajectories
    from netfeat.experiments.casestudy.run import run_trials
    from netfeat.scenarios.paper import PaperScenario

    cfg = RunConfig(scenario=PaperScenario(robots=3, horizon=4, steps=6, landmarks=80, budget=2),
                    methods=("leverage", "uniform"), betas=(1.0,), corollary=False, seeds=1, workers=1)
    results = run_trials(cfg)
    _trajectories(tmp_path, cfg, results)
    by = {r.scenario.method: r for r in results}
    assert not np.array_equal(by["leverage"].truth, by["uniform"].truth)  # the loop is closed
    for m in ("leverage", "uniform"):
        np.testing.assert_array_equal(np.loadtxt(tmp_path / "trajectories" / f"{m}_truth_robot01.txt")[:, 1:4],
                                      by[m].truth[:, 1])
    assert not list((tmp_path / "trajectories").glob("truth_*"))


def test_filename_padding():
    assert trajectory_filename("truth", 3, 10) == "truth_robot03.txt"
    assert trajectory_filename("greedy", 7, 120) == "greedy_robot007.txt"


def test_evo_ape_equals_rms_of_position_errors(tmp_path, rng):
    file_interface = pytest.importorskip("evo.tools.file_interface")
    from evo.core import metrics, sync

    t, truth, est = _noisy_team(rng)
    paths = write_team_trajectories(tmp_path, t, truth, est)
    for method in ("leverage", "uniform"):
        ours = position_rmse(truth, est[method])
        for i in range(truth.shape[1]):
            ref = file_interface.read_tum_trajectory_file(str(paths[f"{method}_truth"][i]))
            traj = file_interface.read_tum_trajectory_file(str(paths[method][i]))
            ref, traj = sync.associate_trajectories(ref, traj)  # what evo_ape does; a no-op here
            assert ref.num_poses == traj.num_poses == len(t)
            ape = metrics.APE(metrics.PoseRelation.translation_part)  # no alignment, no scale correction
            ape.process_data((ref, traj))
            rmse = ape.get_statistic(metrics.StatisticsType.rmse)
            errors = np.linalg.norm(est[method][:, i] - truth[:, i], axis=1)
            np.testing.assert_allclose(rmse, np.sqrt(np.mean(errors**2)), rtol=1e-12)
            np.testing.assert_allclose(rmse, ours[i], rtol=1e-12)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("evo_ape") is None, reason="the evo_ape command is not installed")
def test_evo_ape_command_line_reads_the_files(tmp_path, rng):
    """``evo_ape tum truth.txt estimate.txt`` works on the files unchanged and prints the same RMSE."""
    t, truth, est = _noisy_team(rng, T=20, N=2)
    paths = write_team_trajectories(tmp_path, t, truth, est)
    run = subprocess.run(
        ["evo_ape", "tum", str(paths["leverage_truth"][1]), str(paths["leverage"][1]), "--no_warnings"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
        env={**os.environ, "HOME": str(tmp_path), "MPLBACKEND": "Agg"},  # evo keeps settings in ~/.evo
    )
    assert run.returncode == 0, run.stderr
    line = next(ln for ln in run.stdout.splitlines() if ln.strip().startswith("rmse"))
    np.testing.assert_allclose(float(line.split()[-1]), position_rmse(truth, est["leverage"])[1], rtol=1e-5)


def test_position_rmse_closed_form():
    truth = np.zeros((4, 2, 3))
    est = np.zeros((4, 2, 3))
    est[:, 0, 0] = [1.0, -1.0, 1.0, -1.0]  # |e| = 1 at every step
    est[0, 1] = [0.0, 2.0, 0.0]  # one error of 2 among 4 steps: sqrt(4 / 4) = 1
    np.testing.assert_allclose(position_rmse(truth, est), [1.0, 1.0])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(times=[0.0, 1.0]), "one per step"),
        (dict(times=[0.0, 2.0, 1.0]), "strictly increasing"),
        (dict(t=np.zeros((3, 2))), r"shape \(K, 3\)"),
        (dict(t=np.full((3, 3), np.nan)), "non-finite"),
    ],
)
def test_write_tum_rejects_bad_input(tmp_path, kwargs, match):
    args = dict(times=[0.0, 1.0, 2.0], R=None, t=np.zeros((3, 3)))
    args.update(kwargs)
    with pytest.raises(InputError, match=match):
        write_tum(tmp_path / "x.txt", **args)
    assert not (tmp_path / "x.txt").exists()


def test_write_tum_needs_an_existing_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        write_tum(tmp_path / "missing" / "x.txt", [0.0], None, np.zeros((1, 3)))


@pytest.mark.parametrize(
    "estimates, match",
    [
        ({"truth": np.zeros((3, 2, 3))}, "reserved"),
        ({"greedy_truth": np.zeros((3, 2, 3))}, "reserved"),
        ({"lev/../x": np.zeros((3, 2, 3))}, "file-name prefix"),
        ({"leverage": np.zeros((3, 1, 3))}, r"must have shape \(3, 2, 3\)"),
    ],
)
def test_write_team_trajectories_rejects_bad_input(tmp_path, estimates, match):
    with pytest.raises(InputError, match=match):
        write_team_trajectories(tmp_path, np.arange(3.0), np.zeros((3, 2, 3)), estimates)
    assert not list(tmp_path.iterdir())  # validated before anything is written

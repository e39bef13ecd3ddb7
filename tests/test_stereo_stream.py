"""Anticipatory selection on the stereo stream: prior, prediction without ground truth, samplers, closed loop."""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from netfeat import FeatureSet, Problem
from netfeat.datasets import load_kitti00
from netfeat.models.stereo import stereo_blocks
from netfeat.selection import LeverageSampler, UniformSampler
from netfeat.streams import stereo as S


@pytest.fixture(scope="module")
def stream():
    return load_kitti00()


def _short(stream, frames: int):
    """The first ``frames`` frames of a stream."""
    o = stream.observations
    keep = o.frame < frames
    obs = dataclasses.replace(o, frame=o.frame[keep], landmark=o.landmark[keep], uv=o.uv[keep], point=o.point[keep])
    return dataclasses.replace(stream, observations=obs, truth_rotation=stream.truth_rotation[:frames],
                               truth_translation=stream.truth_translation[:frames], times=stream.times[:frames],
                               reference=None)


def test_motion_prior_is_the_brute_force_chain_with_gtsam_adjoints():
    gtsam = pytest.importorskip("gtsam")
    rng = np.random.default_rng(0)
    pose = gtsam.Pose3.Expmap(rng.normal(scale=[0.05, 0.05, 0.05, 0.1, 0.1, 1.0]))
    D = (pose.rotation().matrix(), np.asarray(pose.translation()))
    K = 4
    H = S.motion_prior(K, D)
    Qi = np.diag(1 / S.MOTION_SIGMAS**2)
    Ad = pose.inverse().AdjointMap()  # residual of T_k^-1 T_{k+1} = D: xi_{k+1} - Ad(D^-1) xi_k
    ref = np.zeros((6 * K, 6 * K))
    ref[:6, :6] = Qi
    for k in range(K - 1):
        J = np.zeros((6, 6 * K))
        J[:, 6 * k:6 * k + 6] = -Ad
        J[:, 6 * k + 6:6 * k + 12] = np.eye(6)
        ref += J.T @ Qi @ J
    np.testing.assert_allclose(H, ref, rtol=1e-12, atol=1e-9)
    assert np.linalg.eigvalsh(H)[0] > 0


def test_planning_never_reads_the_ground_truth(stream):
    """The plan at frame t depends on the estimated poses only: replacing the truth changes nothing."""
    planner = S.StreamPlanner(stream, 10)
    R, t = stream.reference  # some estimate of frames 0..t-1
    fake = dataclasses.replace(stream, truth_rotation=np.zeros_like(stream.truth_rotation),
                               truth_translation=np.full_like(stream.truth_translation, np.nan))
    a = planner.plan(30, R, t)
    b = S.StreamPlanner(fake, 10).plan(30, R, t)
    np.testing.assert_array_equal(a[0].kept, b[0].kept)
    np.testing.assert_array_equal(a[0].U, b[0].U)
    np.testing.assert_array_equal(a[2], b[2])


def test_prediction_is_constant_velocity_from_the_last_two_estimates(stream):
    R, t = stream.truth_rotation.copy(), stream.truth_translation.copy()
    Rp, tp, D, step = S._predict(R, t, 20, 3)
    assert step is D  # no frame skipped: the motion to frame 20 is one step
    np.testing.assert_allclose(D[0], R[18].T @ R[19], atol=1e-12)
    np.testing.assert_allclose(tp[0], t[19] + R[19] @ D[1], atol=1e-12)
    np.testing.assert_allclose(tp[2] - tp[1], Rp[1] @ D[1], atol=1e-12)


def test_stream_choices_go_through_the_registry_and_equal_the_factor_form_race(stream):
    """The stream's leverage picks (the registry sampler on the frame's Problem) are the exponential race on the
    factor-form scores (netfeat.scores.schur_leverage_scores, which forms no block); uniform's on equal weights."""
    from netfeat.scores import schur_leverage_scores
    from netfeat.selection import get_selector
    from netfeat.selection.sampling import race_keys

    planner = S.StreamPlanner(stream, 10)
    R, t = stream.reference
    fac, cand, prior, _, _ = planner.plan(25, R, t)
    keys = S.selection_keys(3, int(stream.observations.landmark.max()) + 1)[cand[fac.kept]]
    problem = Problem(prior, stereo_blocks(fac))
    r = schur_leverage_scores(prior, fac.schur()).r
    form = fac.schur()  # against the dense path on the blocks (a set without the form)
    blocks = Problem(prior, FeatureSet.from_groups(form.n, form.m, form.block_groups()))
    np.testing.assert_allclose(r, nf_scores(blocks), rtol=0, atol=1e-12 * np.abs(r).max())
    rng = S.frame_rng(3, 25)
    for k in (10, 50):
        lev = S.choose(get_selector("leverage"), fac, prior, k, keys, rng)
        np.testing.assert_array_equal(lev, np.argsort(race_keys(np.maximum(r, 0.0), keys), kind="stable")[:k])
        np.testing.assert_array_equal(lev, LeverageSampler().select(problem, k, keys=keys).selected)
        uni = S.choose(get_selector("uniform"), fac, prior, k, keys, rng)
        np.testing.assert_array_equal(uni, np.argsort(keys, kind="stable")[:k])
        np.testing.assert_array_equal(uni, UniformSampler().select(problem, k, keys=keys).selected)
    assert len(S.choose(get_selector("leverage"), fac, prior, 10**6, keys, rng)) == len(fac.kept)
    sg = [S.choose(get_selector("stochastic-greedy", epsilon=0.3), fac, prior, 8, None, S.frame_rng(s, 25)) for s in (0, 0, 1)]
    assert len(set(sg[0].tolist())) == 8 and np.array_equal(sg[0], sg[1])  # keyed by (seed, frame)
    assert not np.array_equal(sg[0], sg[2])


def nf_scores(problem):
    from netfeat.scores import leverage_scores

    return leverage_scores(problem, solver="dense").r


@pytest.mark.slow
def test_closed_loop_keeps_only_selected_landmarks_and_tracks_the_truth(stream):
    pytest.importorskip("gtsam")
    short = _short(stream, 20)
    planner = S.StreamPlanner(short, 5)
    run = S.run_stream(short, "leverage", 15, seed=1, horizon=5, planner=planner)
    assert np.all(run.kept == 15)
    from netfeat.estimation.metrics import ate

    all_run = S.run_stream(short, "all", None, planner=planner)
    # 20 frames, 17 m: both within a few decimetres of the truth after alignment.
    assert ate(run.translation, short.truth_translation) < 0.5
    assert ate(all_run.translation, short.truth_translation) < 0.5
    assert np.all(all_run.kept == np.bincount(planner.obs.frame))


@pytest.mark.slow
def test_cli_writes_summary_figure_and_trajectories_and_refuses_a_used_out(stream, tmp_path):
    pytest.importorskip("gtsam")
    data = tmp_path / "data"
    data.mkdir()
    short = _short(stream, 16)
    o = short.observations
    np.savetxt(data / "stereo_factors.txt", np.column_stack([o.frame, o.landmark, o.uv, o.point]),
               fmt=["%d", "%d"] + ["%.6f"] * 6)
    c = short.calibration
    (data / "calibration.txt").write_text(f"{c.fx} {c.fy} 0 {c.cx} {c.cy} {c.baseline}\n")
    np.savetxt(data / "groundtruth_poses.txt",
               np.concatenate([short.truth_rotation, short.truth_translation[:, :, None]], axis=2).reshape(16, 12))
    np.savetxt(data / "times.txt", short.times)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "netfeat", "stereo", "--data", str(data), "--budget", "8", "--method", "leverage",
           "uniform", "all", "--seeds", "2", "--horizon", "4", "--out", str(out), "--no-progress"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["budgets"] == [8] and summary["seeds"] == 2 and summary["frames"] == 16
    assert {row["method"] for row in summary["runs"]} == {"leverage", "uniform", "all"}
    assert summary["by_method"]["leverage"]["8"]["ate_m"]["n"] == 2
    assert summary["comparisons"]["8"]["ate_m"]["verdict"] in ("supported", "contradicted", "not shown")
    assert (out / "stereo_ate.png").stat().st_size > 10_000
    assert (out / "trajectories" / "leverage_k8_s1.tum").is_file() and (out / "trajectories" / "all.kitti").is_file()
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "already holds" in again.stderr and again.stderr.count("\n") == 1
    bad_cmd = list(cmd)
    bad_cmd[cmd.index("--data") + 1] = str(tmp_path / "nothing")
    bad_cmd[cmd.index("--out") + 1] = str(tmp_path / "o2")
    bad = subprocess.run(bad_cmd, capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "not a folder" in bad.stderr and "Traceback" not in bad.stderr
    shutil.rmtree(out)


def test_study_settings_are_checked_before_anything_runs(stream, tmp_path):
    import argparse

    from netfeat.errors import ConfigError
    from netfeat.experiments.stereo.cli import settings
    from netfeat.experiments.stereo.study import run_study

    for kwargs, match in (({"budgets": [0]}, r"integers in \[1, 100,000\]"), ({"budgets": [10**30]}, "100,000"),
                          ({"budgets": [5], "seeds": 10**9}, r"\[1, 10,000\]"), ({"budgets": [5], "methods": ["best"]}, "Unknown"),
                          ({"budgets": [], "methods": ["uniform"]}, "at least one --budget"),
                          ({"budgets": [5], "seeds": 0}, "--seeds"), ({"budgets": [5], "horizon": 0}, "--horizon")):
        with pytest.raises(ConfigError, match=match):
            run_study(stream, **kwargs)
    cfg = tmp_path / "s.toml"
    cfg.write_text("[stereo]\nbudgets = [3]\nsedes = 2\n")
    a = argparse.Namespace(config=str(cfg), budget=None, method=None, seeds=None, horizon=None, selector_option=None)
    with pytest.raises(ConfigError, match="unknown key 'sedes'"):
        settings(a)
    cfg.write_text("[stereo]\nbudgets = [3]\nseeds = 2\n")
    assert settings(a)["budgets"] == [3] and settings(argparse.Namespace(**{**vars(a), "budget": [7]}))["budgets"] == [7]


def test_comparisons_state_the_paired_ratio_and_the_verdict_of_netfeat_stats():
    """A higher error of leverage on every seed is "contradicted", not "supported" (the rule of the run's claims)."""
    from types import SimpleNamespace

    from netfeat.experiments.stereo.study import ScoredRun, StereoStudy
    from netfeat.experiments.stereo.summary import comparisons, interval_json
    from netfeat.stats import paired_ratio

    keys = ("ate_m", "rpe_translation_percent", "rpe_rotation_deg_per_m")
    lev = [1.10, 1.21, 1.15, 1.30]
    uni = [1.00, 1.05, 1.01, 1.12]
    runs = [ScoredRun(SimpleNamespace(method=m, budget=5, seed=s), {k: v[s] * (0.5 if k != "ate_m" else 1.0)
                                                                  if m == "leverage" else uni[s] for k in keys})
            for m, v in (("leverage", lev), ("uniform", uni)) for s in range(4)]
    out = comparisons(StereoStudy([5], ["leverage", "uniform"], 4, 3, runs))["5"].to_json()
    iv = paired_ratio(lev, uni)
    assert out["seeds"] == 4 and out["ate_m"]["verdict"] == "contradicted"
    assert out["ate_m"]["ratio"] == {"n": 4, "mean": iv.mean, "sd": iv.sd, "low": iv.low, "high": iv.high}
    assert out["ate_m"]["ratio"] == interval_json(iv)
    assert out["rpe_translation_percent"]["verdict"] == "supported"  # half of leverage's error: below 1
    one = comparisons(StereoStudy([5], ["leverage", "uniform"], 1, 3, [r for r in runs if r.run.seed == 0]))["5"]
    assert one.to_json()["ate_m"]["verdict"] == "not shown" and one.to_json()["ate_m"]["ratio"]["low"] is None


@pytest.mark.parametrize("line, match", [
    ("budgets = 10", "budgets must be a list of integers"),
    ('methods = "uniform"', "methods must be a list of method names"),
    ("budgets = [3.5]", "budgets must be a list of integers"),
    ("budgets = [true]", "budgets must be a list of integers"),
    ('seeds = "2"', "seeds must be an integer"),
    ("horizon = 2.0", "horizon must be an integer"),
    ("selector_options = 3", "selector_options must be a table"),
])
def test_config_values_are_type_checked(tmp_path, line, match):
    """Issue 29, cause 11: a TOML value of the wrong type is one ConfigError, never a TypeError or a string
    iterated by character ("Unknown stereo method 'u'")."""
    import argparse

    from netfeat.errors import ConfigError
    from netfeat.experiments.stereo.cli import settings

    cfg = tmp_path / "s.toml"
    cfg.write_text(f"[stereo]\n{line}\n")
    a = argparse.Namespace(config=str(cfg), budget=None, method=None, seeds=None, horizon=None, selector_option=None)
    with pytest.raises(ConfigError, match=match):
        settings(a)


def test_selector_options_go_to_the_methods_that_take_them(tmp_path):
    import argparse

    from netfeat.errors import ConfigError
    from netfeat.experiments.stereo.cli import settings
    from netfeat.experiments.stereo.study import method_options

    a = argparse.Namespace(config=None, budget=[5], method=["stochastic-greedy", "uniform"], seeds=None, horizon=None,
                           selector_option=["epsilon=0.2", "measure=trace"])
    cfg = settings(a)
    assert cfg["selector_options"] == {"epsilon": 0.2, "measure": "trace"}
    per = method_options(cfg["methods"], cfg["selector_options"])
    assert per == {"stochastic-greedy": {"epsilon": 0.2, "measure": "trace"}, "uniform": {}}
    with pytest.raises(ConfigError, match="'draws' applies to leverage, uniform"):
        method_options(["lazy-greedy"], {"draws": 3})
    with pytest.raises(ConfigError, match="--method stochastic-greedy"):
        method_options(["stochastic-greedy"], {"epsilon": 2.0})
    with pytest.raises(ConfigError, match="NAME=VALUE"):
        settings(argparse.Namespace(**{**vars(a), "selector_option": ["epsilon"]}))


@pytest.mark.slow
def test_skipped_frames_floor_and_excess(stream):
    """A stream whose frames 6 and 9-10 carry no observation: runs plan and estimate the other frames only (the
    motion spans the gap), the trajectory files and scores cover those frames; floor keeps all but one observation
    a frame; excess_m is the distance from the all-features run (0 for itself)."""
    pytest.importorskip("gtsam")
    from netfeat.experiments.stereo.study import run_study
    from netfeat.experiments.stereo.summary import summarize

    short = _short(stream, 18)
    o = short.observations
    keep = ~np.isin(o.frame, [6, 9, 10])
    obs = dataclasses.replace(o, frame=o.frame[keep], landmark=o.landmark[keep], uv=o.uv[keep], point=o.point[keep])
    gappy = dataclasses.replace(short, observations=obs)
    study = run_study(gappy, [10], ["leverage", "all", "floor"], seeds=2, horizon=3)
    frames = [f for f in range(18) if f not in (6, 9, 10)]
    runs = {r.name: r for r in study.runs}
    assert set(runs) == {"leverage_k10_s0", "leverage_k10_s1", "all", "floor_s0", "floor_s1"}
    for r in study.runs:
        assert r.run.frames.tolist() == frames and len(r.run.translation) == len(frames)
        assert r.metrics["ate_m"] < 0.5  # 15 m of driving: within decimetres of the truth across the gaps
    assert runs["all"].metrics["excess_m"] < 1e-12 and 1e-6 < runs["floor_s0"].metrics["excess_m"] < 0.1
    assert np.array_equal(runs["floor_s0"].run.kept, runs["all"].run.kept - 1)
    assert not np.array_equal(runs["floor_s0"].run.translation, runs["floor_s1"].run.translation)
    summary = summarize(study, gappy).to_json()
    assert summary["estimated_frames"] == 15 and summary["frames"] == 18
    assert summary["by_method"]["floor"]["all"]["ate_m"]["n"] == 2 and "excess_m" in summary["runs"][0]


def test_a_ground_truth_that_never_moves_is_refused_before_any_run(stream):
    """Issue 29, cause 6: ground truth that never moves divided the RPE by a zero path after the whole run."""
    from netfeat.errors import ConfigError
    from netfeat.experiments.stereo.study import run_study

    still = dataclasses.replace(_short(stream, 20), truth_translation=np.zeros((20, 3)))
    with pytest.raises(ConfigError, match="does not move from frame 0 to frame 10"):
        run_study(still, [5], ["uniform"], seeds=1, horizon=2)


def test_a_claimed_out_folder_is_refused_to_a_second_study(tmp_path):
    """Issue 29, cause 4: two netfeat stereo runs into one new --out both passed the check and moved their
    outputs in piece by piece."""
    from netfeat.errors import InputError
    from netfeat.experiments.stereo.writer import LOCK, claimed

    with claimed(tmp_path):
        assert (tmp_path / LOCK).exists()
        with pytest.raises(InputError, match="Another netfeat stereo is writing into"):
            with claimed(tmp_path):
                pass
    assert not (tmp_path / LOCK).exists()
    with claimed(tmp_path):  # released: the next study may claim it
        pass


def test_estimator_failures_are_one_line(stream):
    """Issue 29, cause 5: GTSAM's exceptions are an EstimatorError, and the estimator says it failed."""
    pytest.importorskip("gtsam")
    from netfeat.errors import EstimatorError, InputError
    from netfeat.estimation import make_stream_estimator

    est = make_stream_estimator("stereo-isam2", stream.calibration)
    o = stream.observations
    rows = np.flatnonzero(o.frame == 0)[:1]
    est.add_frame(0, np.eye(3), np.zeros(3), None, o.landmark[rows], o.uv[rows], o.point[rows], o.frame[rows])
    # Frame 2 observes landmarks no frame before saw, in frame 1 only: nothing initialises them.
    lm = np.array([10**6, 10**6 + 1])
    with pytest.raises(EstimatorError, match="GTSAM iSAM2 failed at frame 2") as exc:
        est.add_frame(2, np.eye(3), np.zeros(3), (np.eye(3), np.zeros(3)), lm, o.uv[:2], o.point[:2], np.array([1, 1]))
    assert est.failed and isinstance(exc.value, InputError) and "\n" not in str(exc.value)


@pytest.mark.parametrize("args, match", [
    (["--budget", "5", "--method", "stochastic-greedy", "--selector-option", "epsilon=2"], "epsilon"),
    pytest.param(["--budget", "5", "--seeds", "1000000000", "--method", "uniform"], "--seeds must be an integer in",
                 marks=pytest.mark.slow),
    pytest.param(["--budget", "5", "--frames", "0-153", "--data", "."], "give it or --data, not both", marks=pytest.mark.slow),
])
def test_cli_refusals_are_one_line_and_leave_no_folder(tmp_path, args, match):
    """Checked before the progress bar starts (its output on stderr made a refusal more than one line)."""
    out = tmp_path / "new"
    r = subprocess.run([sys.executable, "-m", "netfeat", "stereo", *args, "--out", str(out)], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and match in r.stderr, r.stderr
    assert not out.exists()

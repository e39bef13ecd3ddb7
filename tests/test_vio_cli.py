"""``netfeat vio``: bad input is one line and exit status 2; a study on a short copy of the stream writes
summary.json, TUM trajectories that evo scores as the summary does, and the figure."""

from __future__ import annotations

import json
import lzma
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from netfeat.cli import main

FRAMES = 150  # 4.9 s static, then 2.6 s of motion


def _shipped(name: str) -> list[str]:
    from netfeat import data

    with resources.as_file(resources.files(data).joinpath("euroc_v1_01", name + ".xz")) as p:
        return lzma.open(p, "rt").read().splitlines()


@pytest.fixture(scope="module")
def short_data(tmp_path_factory) -> Path:
    """The stream's first FRAMES frames as a data folder."""
    root = tmp_path_factory.mktemp("euroc_short")
    csv = _shipped("eqvio_processed_30s.csv")
    t_end = 0.05 * (FRAMES - 1) + 1e-3
    keep = [csv[0]] + [line for line in csv[1:] if line.startswith("meta,")
                       or (line.startswith("vision_feature,") and int(line.split(",")[4]) < FRAMES)
                       or (line.startswith("imu,") and float(line.split(",")[2]) <= t_end)]
    (root / "eqvio_processed_30s.csv").write_text("\n".join(keep) + "\n")
    gt = _shipped("groundtruth_first31s.txt")
    t0 = 1403715273.2621431
    rows = [gt[0]] + [line for line in gt[1:] if float(line.split()[0]) * 1e-9 - t0 <= t_end]
    (root / "groundtruth_first31s.txt").write_text("\n".join(rows) + "\n")
    return root


def _fails(capsys, args, match: str):
    try:
        status = main(args)
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and match in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("args, match", [
    (["--budget", "0"], "a budget must be an integer in [1, 1000]; got 0"),
    (["--budget", "4", "--seeds", "0"], "seeds must be an integer in [1, 10000]; got 0"),
    (["--budget", "4", "--horizon", "0"], "horizon must be an integer in [1, 200]; got 0"),
    (["--budget", "4", "--floor-seeds", "-1"], "floor_seeds must be an integer"),
    (["--budget", "4", "--method", "magic"], "Unknown method 'magic'"),
    (["--budget", "4", "--method", "decentralized-leverage"], "Unknown method 'decentralized-leverage'"),
    (["--method", "leverage"], "Give --budget K"),
    (["--budget", "x"], "invalid int value"),
])
def test_bad_flags(tmp_path, capsys, args, match):
    _fails(capsys, ["vio", *args, "--out", str(tmp_path / "o")], match)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("table, match", [
    ("seeds = 'ten'", "seeds must be an integer"),
    ("seeds = true", "seeds must be an integer"),
    ("budgets = 4", "budgets must be a list of integers"),
    ("budgets = [4.5]", "a budget must be an integer"),
    ("methods = 'leverage'", "methods must be a non-empty list of names"),
    ("horizon = 2.0", "horizon must be an integer"),
    ("speed = 1", "unknown key 'speed'"),
])
def test_bad_config(tmp_path, capsys, table, match):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"[vio]\nbudgets = [4]\n{table}\n" if not table.startswith("budgets") else f"[vio]\n{table}\n")
    _fails(capsys, ["vio", "--config", str(cfg), "--out", str(tmp_path / "o")], match)
    cfg.write_text("[vio\n")
    _fails(capsys, ["vio", "--config", str(cfg), "--out", str(tmp_path / "o")], "is not valid TOML")


def test_bad_data_folder(tmp_path, capsys, short_data):
    _fails(capsys, ["vio", "--data", str(tmp_path / "none"), "--budget", "4", "--out", str(tmp_path / "o")], "is not a folder")
    bad = tmp_path / "bad"
    bad.mkdir()
    lines = (short_data / "eqvio_processed_30s.csv").read_text().splitlines()
    i = next(i for i, line in enumerate(lines) if line.startswith("imu,"))
    lines[i] = lines[i].replace("imu,", "imu,x", 1)
    (bad / "eqvio_processed_30s.csv").write_text("\n".join(lines) + "\n")
    (bad / "groundtruth_first31s.txt").write_text((short_data / "groundtruth_first31s.txt").read_text())
    _fails(capsys, ["vio", "--data", str(bad), "--budget", "4", "--out", str(tmp_path / "o")], f"line {i + 1}: t_abs = 'x1403715273.2621431' is not a number")


def test_out_holding_a_study_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    _fails(capsys, ["vio", "--budget", "4", "--out", str(out)], "already holds summary.json")
    assert (out / "summary.json").read_text() == "{}"


def _evo_ate(gt: Path, est: Path) -> float:
    from evo.core import metrics, sync
    from evo.tools import file_interface

    ref, traj = file_interface.read_tum_trajectory_file(str(gt)), file_interface.read_tum_trajectory_file(str(est))
    ref, traj = sync.associate_trajectories(ref, traj)
    traj.align(ref, correct_scale=False)  # evo_ape ... -a
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, traj))
    return float(ape.get_statistic(metrics.StatisticsType.rmse))


@pytest.mark.slow
def test_study_writes_everything_and_evo_agrees(tmp_path, capsys, short_data):
    out = tmp_path / "study"
    args = ["vio", "--data", str(short_data), "--budget", "4", "--method", "leverage", "uniform", "all",
            "--seeds", "2", "--floor-seeds", "2", "--horizon", "6", "--workers", "1", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["format"] == "netfeat-vio-summary-v1"
    assert {(r["method"], r["budget"], r["seed"]) for r in s["runs"]} == {
        ("leverage", 4, 0), ("leverage", 4, 1), ("uniform", 4, 0), ("uniform", 4, 1), ("all", None, 0),
        ("all", None, 1), ("floor", None, 0), ("floor", None, 1)}
    for key in ("ate_m", "ate_sim3_m", "ate_smoothed_m", "rpe_translation_m", "selection_ms_per_frame",
                "estimator_ms_per_frame", "landmarks", "failed"):
        assert all(key in r for r in s["runs"])
    cell = s["by_method"]["leverage"]["4"]
    assert cell["n"] == 2 and set(cell) >= {"n", "mean", "sd", "std", "low", "high"} and cell["std"] == cell["sd"]
    cmp = s["comparisons"]["4"]["leverage/uniform"]["ate_m"]
    assert cmp["verdict"] in ("supported", "not shown", "contradicted") and cmp["n"] == 2
    assert s["floor"]["n"] == 2
    gt = out / "trajectories" / "groundtruth.tum"
    for r in s["runs"]:
        assert (out / r["trajectory_smoothed"]).is_file()
        if not r["failed"]:
            assert abs(_evo_ate(gt, out / r["trajectory"]) - r["ate_m"]) < 1e-3
            assert abs(_evo_ate(gt, out / r["trajectory_smoothed"]) - r["ate_smoothed_m"]) < 1e-3
    assert (out / "vio_ate.png").stat().st_size > 10_000
    assert not [p for p in out.iterdir() if p.name.startswith(".vio-")]  # the temporary folder is gone
    _fails(capsys, args, "already holds")
    assert np.isfinite(cell["mean"])

"""No ground truth in the camera planner or the estimators: with the sensor's outputs replayed and the
true landmark array poisoned (NaN) after the draws, a trial plans, selects and estimates exactly as
before.  The same poisoning changes the paper planner's plans (which values features at the map's true
points, the paper's model), so the check can fail."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation.loop import TrialLoop

SENSORS = ("_detections", "_nonlinear_bearings", "_linear_bearings")


def _run(sc: PaperScenario, steps: int, tape: dict | None = None, poison: bool = False):
    """(chosen ids per step, estimate per step, the sensor tape) of ``steps`` steps of a trial."""
    loop = TrialLoop(sc)
    record = tape is None
    tape = {name: [] for name in SENSORS} if record else {k: list(v) for k, v in tape.items()}
    for name in SENSORS:
        real = getattr(loop, name)
        if record:
            def wrapped(*args, _real=real, _name=name):
                out = _real(*args)
                tape[_name].append(out)
                return out
        else:
            def wrapped(*args, _name=name):
                return tape[_name].pop(0)
        setattr(loop, name, wrapped)
    if poison:
        loop.landmarks[:] = np.nan  # the truth, as only the sensor may read it
    chosen, means = [], []
    for _ in range(steps):
        _, ids = loop.select(loop.plan())
        loop.advance(ids)
        chosen.append(ids.tolist())
        means.append(loop.filter.estimate()[0])
    return chosen, means, tape


def _check(sc, steps):
    chosen, means, tape = _run(sc, steps)
    assert sum(len(c) for c in chosen) > 0
    chosen2, means2, _ = _run(sc, steps, tape, poison=True)
    assert chosen2 == chosen
    for a, b in zip(means, means2):
        np.testing.assert_array_equal(a, b)


SMALL = dict(robots=4, horizon=6, steps=12, landmarks=90, budget=4, seed=3)


@pytest.mark.parametrize("world", ["nonlinear", "linear"])
def test_camera_planner_and_filter_never_read_the_true_landmarks(world):
    _check(PaperScenario(**SMALL, world=world, planner="camera", method="greedy"), 10)


def test_the_filter_never_reads_the_true_landmarks_with_the_paper_planner_either():
    """In the nonlinear world the estimator gets the robots' own points with either planner; the paper
    planner itself reads the map (true points), so its plans change once they are poisoned."""
    sc = PaperScenario(**SMALL, world="nonlinear", planner="paper", method="leverage")
    chosen, _, tape = _run(sc, 8)
    try:
        chosen2 = _run(sc, 8, tape, poison=True)[0]
    except (ValueError, np.linalg.LinAlgError):  # NaN points may also be refused outright
        chosen2 = None
    assert chosen2 != chosen  # the paper planner reads the map's (true) points: the check sees it


def test_isam2_never_reads_the_true_landmarks():
    pytest.importorskip("gtsam")
    _check(PaperScenario(**SMALL, world="nonlinear", estimator="isam2", planner="camera", method="leverage"), 8)


# -- the scenario key -----------------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["cam", "Camera", "", 3, True, ["camera"]])
def test_a_bad_planner_is_one_line_with_exit_status_2(tmp_path, capsys, value):
    import tomli_w

    from netfeat.cli import main

    cfg = tmp_path / "c.toml"
    cfg.write_text(tomli_w.dumps({"scenario": {"planner": value}}))
    assert main(["run", "--config", str(cfg), "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "planner" in err and "Traceback" not in err
    assert not (tmp_path / "runs").exists()  # nothing written


def test_planner_defaults_and_config_round_trip():
    import tomllib

    from netfeat.errors import ConfigError
    from netfeat.experiments.casestudy.config import config_from_dict, dump_config

    assert PaperScenario().planner_model == "paper"
    assert PaperScenario(world="nonlinear").planner_model == "camera"
    assert PaperScenario(world="nonlinear", planner="paper").planner_model == "paper"
    assert "planner" not in PaperScenario().to_dict()  # configs and sweep ids of runs that do not set it are unchanged
    cfg = config_from_dict({"scenario": {"planner": "camera"}})
    assert cfg.scenario.planner == "camera"
    assert tomllib.loads(dump_config(cfg))["scenario"]["planner"] == "camera"
    with pytest.raises(ConfigError, match="'planner' parameter must be one of paper, camera"):
        PaperScenario(planner="stereo")

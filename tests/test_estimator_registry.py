"""The estimator registry: names, declared options (validated, listed), the case study's dispatch through it."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.errors import ConfigError
from netfeat.estimation import Estimator, TeamFilter
from netfeat.estimation.gtsam_support import gtsam_available
from netfeat.estimation.registry import (
    ESTIMATORS,
    EstimatorSetting,
    check_estimator_options,
    describe_estimators,
    fitted_relinearize_threshold,
    make_estimator,
)
from netfeat.experiments.casestudy.config import config_from_dict, dump_config, load_config
from netfeat.scenarios.paper import PaperScenario
from netfeat.simulation.world import estimator_for

needs_gtsam = pytest.mark.skipif(not gtsam_available(), reason="gtsam is not installed")

MEAN = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
COV = 0.01 * np.eye(6)


def test_every_estimator_declares_documented_options():
    assert {"filter", "isam2"} <= set(ESTIMATORS)
    listing = "\n".join(describe_estimators())
    for name, cls in ESTIMATORS.items():
        assert listing.count(f"{name}: ") >= 1
        defaults = check_estimator_options(name)
        assert defaults == {o.name: o.default for o in cls.options}
        for o in cls.options:
            assert o.doc and o.kind in ("int", "float") and f"    {o.name} (" in listing


def test_filter_is_built_without_gtsam():
    est = make_estimator("filter", MEAN, COV)
    assert isinstance(est, TeamFilter) and isinstance(est, Estimator)


@pytest.mark.parametrize("name, options, match", [
    ("nope", {}, "must be one of"),
    ("filter", {"lag": 3}, "Unknown option.*'lag'.*its options: none"),
    ("isam2", {"max_iterations": 0}, r"max_iterations.*\[1, 1000\]"),
    ("isam2", {"max_iterations": 2.5}, "must be an int"),
    ("isam2", {"relinearize_threshold": -1.0}, "relinearize_threshold"),
    ("isam2", {"relinearize_threshold": float("nan")}, "finite"),
    ("isam2", {"relinearize_skip": True}, "must be an int"),
])
def test_bad_options_are_one_config_error(name, options, match):
    with pytest.raises(ConfigError, match=match):
        check_estimator_options(name, options)
    with pytest.raises(ConfigError, match=match):
        make_estimator(name, MEAN, COV, **options)


def test_scenario_options_from_both_spellings():
    """The old ``isam2_*`` keys and ``estimator_options`` give the same options; both at once must agree."""
    old = PaperScenario(estimator="filter", isam2_max_iterations=4, isam2_relinearize_skip=2)
    assert old.estimator_settings == {}  # the filter has no options: the isam2 keys do not reach it
    pytest.importorskip("gtsam")
    a = PaperScenario(estimator="isam2", isam2_max_iterations=4, isam2_relinearize_threshold=0.02)
    b = PaperScenario(estimator="isam2", estimator_options={"max_iterations": 4, "relinearize_threshold": 0.02})
    assert a.estimator_settings == b.estimator_settings == {"max_iterations": 4, "relinearize_threshold": 0.02,
                                                            "relinearize_skip": 1}
    assert PaperScenario(estimator="isam2", isam2_max_iterations=4,
                         estimator_options={"max_iterations": 4}).estimator_settings["max_iterations"] == 4
    with pytest.raises(ConfigError, match="once"):
        PaperScenario(estimator="isam2", isam2_max_iterations=4, estimator_options={"max_iterations": 5})
    assert hash(b) == hash(b.replace())  # the options are kept hashable (the scenario is a cache key)


def test_options_round_trip_through_toml(tmp_path):
    cfg = config_from_dict({"scenario": {"estimator_options": {}}})
    assert "estimator_options" not in cfg.scenario.to_dict()  # empty: the old configs and ids stay as they were
    assert "estimator_options" not in dump_config(load_config(None))
    pytest.importorskip("gtsam")
    cfg = config_from_dict({"scenario": {"estimator": "isam2", "estimator_options": {"max_iterations": 3}}})
    path = tmp_path / "c.toml"
    path.write_text(dump_config(cfg))
    again = load_config(str(path))
    assert again.scenario == cfg.scenario and again.scenario.estimator_settings["max_iterations"] == 3
    with pytest.raises(ConfigError, match="must be a table"):
        config_from_dict({"scenario": {"estimator_options": [1, 2]}})


@needs_gtsam
def test_case_study_dispatch_goes_through_the_registry():
    from netfeat.estimation.isam2 import TeamISAM2
    from netfeat.estimation.isam2_pose3 import TeamISAM2Pose3

    lin = estimator_for(PaperScenario(estimator="isam2", robots=2), MEAN, COV)
    assert type(lin) is TeamISAM2 and lin.relinearize_threshold is None  # linear: exact, no relinearization
    sc = PaperScenario(estimator="isam2", world="nonlinear", robots=2, sigma_angle=0.006,
                       estimator_options={"max_iterations": 3})
    nl = estimator_for(sc, MEAN, COV)
    assert type(nl) is TeamISAM2Pose3 and nl.max_iterations == 3
    assert nl.relinearize_threshold == pytest.approx(fitted_relinearize_threshold(0.006, 3.4)) == sc.relinearize_threshold
    assert nl.landmark_prior_std == sc.max_range
    setting = EstimatorSetting(world="nonlinear", sigma_angle=0.006, max_range=6.0)
    same = make_estimator("isam2", MEAN, COV, setting, max_iterations=3)
    assert (same.relinearize_threshold, same.max_iterations) == (nl.relinearize_threshold, 3)
    with pytest.raises(ConfigError, match="world"):
        make_estimator("isam2", MEAN, COV, EstimatorSetting(world="curved"))

"""Every estimator of the trial loop satisfies :class:`netfeat.estimation.Estimator`, at run time and for mypy."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from netfeat.estimation import Estimator, TeamFilter
from netfeat.estimation.gtsam_support import gtsam_available

ROOT = Path(__file__).resolve().parents[1]


def _start(N: int = 2) -> tuple[np.ndarray, np.ndarray]:
    return np.arange(3.0 * N).reshape(N, 3), 0.25 * np.eye(3 * N)


def test_the_filter_is_an_estimator():
    assert isinstance(TeamFilter(*_start()), Estimator)


@pytest.mark.skipif(not gtsam_available(), reason="gtsam is not installed")
def test_both_isam2_back_ends_are_estimators():
    from netfeat.estimation import TeamISAM2
    from netfeat.estimation.isam2_pose3 import TeamISAM2Pose3

    assert isinstance(TeamISAM2(*_start(), relinearize_threshold=None), Estimator)
    assert isinstance(TeamISAM2Pose3(*_start()), Estimator)


def test_an_object_without_commit_is_not_an_estimator():
    class Partial:
        N, landmarks = 2, []

        def estimate(self): ...
        def predict(self, control, process_noise, transition=None): ...
        def update_relative(self, weights, measurements): ...
        def update_bearing(self, robot, landmark, jacobian, z, sigma): ...
        def update_unit_bearings(self, observations, sigma_angle, map_points, camera_offset=None): ...
        def marginalize_landmarks(self, keep): ...

    assert not isinstance(Partial(), Estimator)
    Partial.commit = lambda self: None  # type: ignore[attr-defined]
    assert isinstance(Partial(), Estimator)


@pytest.mark.slow
@pytest.mark.typecheck
@pytest.mark.skipif(importlib.util.find_spec("mypy") is None, reason="mypy is not installed")
def test_mypy_accepts_every_estimator_and_refuses_a_wrong_signature(tmp_path):
    """Statically too: each class is assignable to ``Estimator``; a ``commit`` that takes an argument is not."""
    snippet = tmp_path / "estimators_typed.py"
    snippet.write_text(textwrap.dedent("""
        import numpy as np
        from netfeat.estimation import Estimator, TeamFilter, TeamISAM2
        from netfeat.estimation.isam2_pose3 import TeamISAM2Pose3

        def check(mu: np.ndarray, S: np.ndarray) -> list[Estimator]:
            return [TeamFilter(mu, S), TeamISAM2(mu, S), TeamISAM2Pose3(mu, S)]

        class Wrong(TeamFilter):
            def commit(self, now: bool) -> None: ...  # type: ignore[override]

        wrong: Estimator = Wrong(np.zeros((1, 3)), np.eye(3))
    """))
    env = {**os.environ, "MYPYPATH": str(ROOT / "src")}  # netfeat from its source, not the editable install's hook
    r = subprocess.run([sys.executable, "-m", "mypy", "--no-error-summary", str(snippet)], capture_output=True,
                       text=True, cwd=ROOT, timeout=400, env=env)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    assert len(errors) == 1 and "Wrong" in errors[0] and "Estimator" in errors[0], r.stdout + r.stderr

"""The scaling harness (netfeat.bench.scaling) and its figure, at tiny sizes."""

from __future__ import annotations

import numpy as np
import pytest

from netfeat.bench.scaling import format_slopes, run_scaling
from netfeat.errors import InputError

# Every test measures in fresh subprocesses.
pytestmark = pytest.mark.slow


def test_run_scaling_measures_fits_and_plots(tmp_path):
    res = run_scaling((4, 6, 3), methods=("dense", "sparse"), horizon=2, landmarks_per_robot=8, seed=1)
    assert [p["N"] for p in res.problems] == [3, 4, 6]
    assert all(r["status"] == "ok" for r in res.rows) and not res.stops
    sparse = res.ran("sparse")
    assert [r["N"] for r in sparse] == [3, 4, 6]
    assert all(r["seconds"] > 0 and r["peak_rss_bytes"] > 10 * 2**20 for r in sparse)
    xs, ys = np.log([r["N"] for r in sparse]), np.log([r["seconds"] for r in sparse])
    assert res.slopes["sparse"]["time"] == pytest.approx(np.polyfit(xs, ys, 1)[0])
    assert all("runs at every size" in line for line in format_slopes(res))
    from netfeat.plotting.scaling import save_scaling_figure

    path = save_scaling_figure(res, tmp_path / "s.png")
    assert path.stat().st_size > 10_000


def test_run_scaling_stops_a_method_past_its_limits():
    res = run_scaling((3, 4), methods=("dense",), horizon=2, landmarks_per_robot=8, seed=1, time_limit_s=1e-9)
    rows = {r["N"]: r for r in res.rows}
    assert rows[3]["seconds"] is not None and rows[4]["seconds"] is None
    assert res.stops["dense"] == {"N": 3, "reason": "measured past the limits"}
    assert rows[4]["status"] == "stopped at a smaller N"
    # predicted from the memory it would need: 3 x 8 n^2 bytes
    res = run_scaling((3,), methods=("dense",), horizon=2, landmarks_per_robot=8, seed=1, memory_limit_bytes=1000)
    assert res.rows[0]["seconds"] is None and "memory" in res.stops["dense"]["reason"]


def test_run_scaling_rejects_unknown_methods():
    with pytest.raises(InputError, match="Unknown scaling method"):
        run_scaling((3,), methods=("qr",))

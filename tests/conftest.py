"""Shared fixtures for the netfeat core suite: small seeded problems and scenes.

``tests/reference.py`` holds the dense brute-force implementations the library is checked
against; this file puts the tests folder on ``sys.path`` so test modules can
``import reference`` under ``--import-mode=importlib``.
"""

from __future__ import annotations

import os
import sys

# The suite works on small dense matrices: one BLAS thread is fastest, and on a loaded
# 2-core machine threaded OpenBLAS calls (LAPACK potri in particular) can take 0.1 s each
# for a 45 x 45 matrix.  Set before numpy loads; CLI subprocesses inherit it.
if "numpy" not in sys.modules:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import pytest
from hypothesis import settings

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import netfeat as nf  # noqa: E402
import reference  # noqa: E402  (needs the path above)

# Property tests stay fast: a few dozen examples, no per-example deadline (first calls
# pay for numpy/scipy warm-up).
settings.register_profile("netfeat", max_examples=25, deadline=None)
# NETFEAT_HYPOTHESIS_PROFILE=stress for a long search (tests with their own max_examples keep it).
settings.register_profile("stress", max_examples=500, deadline=None)
settings.load_profile(os.environ.get("NETFEAT_HYPOTHESIS_PROFILE", "netfeat"))


@pytest.fixture(scope="session")
def small_problem() -> nf.Problem:
    """A random scene problem with N = 3 robots, M = 4 (n = 45) and 25 candidates."""
    p = nf.random_problem(robots=3, horizon=4, landmarks=60, rng=0)
    assert (p.n, p.m) == (45, 25)
    return p


@pytest.fixture(scope="session")
def tiny_problem() -> nf.Problem:
    """N = 3, M = 3 (n = 36) with 11 candidates of mixed support sizes."""
    p = nf.random_problem(robots=3, horizon=3, landmarks=30, rng=0)
    assert (p.n, p.m) == (36, 11)
    return p


@pytest.fixture(scope="session")
def synthetic_problem() -> nf.Problem:
    """A problem that does not come from a scene: random PSD blocks on random supports."""
    return reference.synthetic_problem(np.random.default_rng(2024), n=18, m=9)


@pytest.fixture
def rng():
    """A fresh seeded Generator for each test."""
    return np.random.default_rng(20261213)

"""Common random numbers: every random draw of a case-study trial keyed by what it is.

A draw is taken from a generator keyed by its meaning, never from a stream consumed in order:

==================  ========================================  =========================================
draw                key                                       value
==================  ========================================  =========================================
process noise       (seed, step, robot)                       row ``robot`` of :func:`process_noise`
link noise          (seed, step, i, j)                        entry ``[i, j]`` of :func:`link_noise`
bearing noise       (seed, step, robot, landmark)             row ``robot`` of :func:`bearing_noise`
selection draws     (seed, step)                              :func:`selection_rng`
first detection     (seed, step, robot, landmark)             the tangent-plane noise of the bearing
                                                              along which the camera planner first
                                                              places a landmark (``TrialLoop``)
==================  ========================================  =========================================

So two methods whose robots see the same landmark at the same step get the same noise on that
bearing, whatever else they selected, and a paired comparison of two methods on one seed measures
the selection and nothing else.  Every generator is :func:`keyed_rng`: numpy's counter-based Philox
seeded by a :class:`numpy.random.SeedSequence` of the key, so a value depends on its key alone.
Each domain has a fixed key length (SeedSequence pads short keys with zeros, so keys of different
lengths could meet otherwise).  Landmarks, the initial state and the samplers' coherent keys keep
their streams of :func:`netfeat.scenarios.paper.stream`: they are drawn once per trial, the same
for every method.
"""

from __future__ import annotations

import numpy as np

__all__ = ["keyed_rng", "process_noise", "link_noise", "bearing_noise", "selection_rng", "DOMAINS"]

#: Domain of each kind of draw (the second word of every key), apart from the streams' 0..5.
DOMAINS = {"process": 11, "link": 12, "bearing": 13, "selection": 14, "nonlinear_bearing": 15, "detection": 16}


def keyed_rng(seed: int, domain: str, *key: int) -> np.random.Generator:
    """The generator of one draw: Philox seeded by ``SeedSequence([seed, DOMAINS[domain], *key])``.

    Examples
    --------
    >>> a = keyed_rng(3, "link", 7).standard_normal(2)
    >>> b = keyed_rng(3, "link", 7).standard_normal(2)
    >>> bool((a == b).all()), bool((a != keyed_rng(3, "link", 8).standard_normal(2)).all())
    (True, True)
    """
    words = [int(seed), DOMAINS[domain], *(int(k) for k in key)]
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(words)))


def process_noise(seed: int, step: int, sqrt_cov: np.ndarray, robots: int) -> np.ndarray:
    """Process noise ``delta`` of every robot at ``step``, (robots, 3): row ``r`` is ``sqrt_cov z_r``.

    ``z`` (robots, 3) are standard normals keyed by (seed, step); row ``r`` depends on (seed, step, r)
    alone (a robot's row does not change with the team's size), so ``delta_r ~ N(0, sqrt_cov sqrt_cov^T)``.
    """
    z = keyed_rng(seed, "process", step).standard_normal((robots, 3))
    return z @ sqrt_cov.T


def link_noise(seed: int, step: int, robots: int) -> np.ndarray:
    """Standard normal noise of every ordered link at ``step``, (robots, robots, 3).

    Entry ``[i, j]`` is the unit noise of the relative measurement of ``x_i - x_j`` (scaled by the link's
    std by the caller); it depends on (seed, step, i, j) alone for a given team size.
    """
    return keyed_rng(seed, "link", step).standard_normal((robots, robots, 3))


def bearing_noise(seed: int, step: int, landmark: int, robots: int) -> np.ndarray:
    """Standard normal noise of the bearings of ``landmark`` at ``step``, (robots, 3): row ``r`` for robot ``r``."""
    return keyed_rng(seed, "bearing", step, landmark).standard_normal((robots, 3))


def selection_rng(seed: int, step: int) -> np.random.Generator:
    """The generator of a selector's draws at ``step`` (independent sampling, stochastic greedy, sketches)."""
    return keyed_rng(seed, "selection", step)

"""Scenes that build problems: random scenes here, the paper's case study in :mod:`netfeat.scenarios.paper`."""

from .random import random_problem, random_scene
from .scene import Scene, camera_looking_along

__all__ = ["Scene", "camera_looking_along", "random_scene", "random_problem"]

"""Information models of the paper (section IV): motion prior, network term, vision term."""

from .geometry import n_states, rotation_zyx, skew, state_index
from .motion import motion_information, stacked_covariance, team_process_noise
from .network import (
    edges_from_weights,
    exponential_weights,
    incidence_matrix,
    laplacian,
    network_information,
    weights_from_graph,
)
from .vision import (
    TRIANGULATION_RTOL,
    VisionTerms,
    bearing_information,
    camera_centres,
    camera_information,
    feature_information,
    observation_jacobians,
    stacked_model,
    visibility,
    world_bearings,
)

__all__ = [
    "n_states", "rotation_zyx", "skew", "state_index",
    "motion_information", "stacked_covariance", "team_process_noise",
    "edges_from_weights", "exponential_weights", "incidence_matrix", "laplacian",
    "network_information", "weights_from_graph",
    "TRIANGULATION_RTOL", "VisionTerms", "bearing_information", "camera_centres", "camera_information", "feature_information",
    "observation_jacobians", "stacked_model", "visibility", "world_bearings",
]

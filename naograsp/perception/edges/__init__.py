"""Model-based tracking of the cube from its edges (paper 001, section III-B: Comport /
Marchand-style model-based tracking with moving edges, after ViSP's vpMbEdgeTracker and vpMe;
section III-C-1: re-initialisation from the last poses).

Modules, in the order a frame goes through them:

- ``box``: the box model (corners, edges, faces, adjacency) and back-face culling;
- ``config``: ``TrackerConfig``, the tracker's thresholds;
- ``sites``: sites sampled along the visible projected edges, silhouette alternatives;
- ``image``: grey levels and Sobel gradients of image cut-outs;
- ``moving_edges``: the search along each site's normal, and the per-edge contrast;
- ``geometry``: the point-to-line distance of eq. 8, its interaction matrix, pose distance;
- ``association``: each site's nearest candidate, residuals and interaction matrix at a pose;
- ``robust``: Tukey's M-estimator and the IRLS virtual visual servoing (eq. 8);
- ``tracker``: ``EdgeTracker`` (tests of a pose, re-initialisation) and ``TrackResult``;
- ``compiled``: the hot path (sites, moving-edge search, association, VVS, scoring) compiled with
  numba, the default (``TrackerConfig.backend``); the numpy modules above are its reference;
- ``compiled_attempt``: those kernels composed into one call per moving-edge pass, with the
  image's grey levels and gradients.
"""

from naograsp.perception.edges.box import BoxModel
from naograsp.perception.edges.config import TrackerConfig
from naograsp.perception.edges.geometry import (
    point_to_line_interaction,
    point_to_line_residual,
    pose_distance,
)
from naograsp.perception.edges.robust import tukey_weights
from naograsp.perception.edges.tracker import EdgeTracker, TrackResult

__all__ = [
    "BoxModel",
    "EdgeTracker",
    "TrackResult",
    "TrackerConfig",
    "point_to_line_interaction",
    "point_to_line_residual",
    "pose_distance",
    "tukey_weights",
]

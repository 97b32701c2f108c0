"""The edge tracker's thresholds (``TrackerConfig``), with the ViSP setting each mirrors.

Paper 001, section III-B (model-based tracking with moving edges, after Comport / Marchand and
ViSP's vpMbEdgeTracker / vpMe) and III-C-1 (re-initialisation from the last poses). The ranges
a config file may set them to, and why, are in ``naograsp.methods.mbt.config``
(``EDGE_TRACKER_BOUNDS``, the mbt's ``[tracker.config]`` table).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TrackerConfig:
    """Thresholds of the edge tracker (defaults tuned for 320x240 and a ~40 px object)."""

    # Moving edges (vpMe).
    sample_step: float = 5.0
    """Distance (px) between two sites along a projected edge (vpMe::setSampleStep)."""
    search_range: int = 10
    """Half-length (px) of the search along the edge normal (vpMe::setRange)."""
    end_margin: float = 3.0
    """No site closer than this (px) to an edge's projected ends (corners are ambiguous)."""
    image_margin: float = 2.0
    """Sites closer than this (px) to the image border are dropped."""
    min_gradient: float = 8.0
    """Minimum |dI/dn| (grey levels / px) of an edge candidate (vpMe::setThreshold)."""
    contrast_ratio: tuple[float, float] | None = (0.4, 2.5)
    """Allowed ratio of a candidate's |gradient| to the edge's remembered one (ViSP mu1/mu2
    contrast test); ``None`` disables it (the sign test is always applied)."""
    n_candidates: int = 3
    """Edge-point hypotheses kept per site (strongest local maxima); the VVS re-associates each
    site with its hypothesis nearest to the current projected line at every iteration.
    1 = ViSP's single maximum-likelihood point."""
    subpixel: bool = True
    """Parabolic sub-pixel refinement of the gradient peak along the normal."""
    sobel_ksize: int = 3
    """Aperture of cv2.Sobel."""
    face_angle_appear_deg: float = 89.0
    """A hidden face becomes visible when seen under less than this angle from its normal."""
    face_angle_disappear_deg: float = 89.7
    """A visible face is dropped when seen under more than this angle (hysteresis)."""
    thin_face_px: float = 6.0
    """A visible face narrower than this (px) is *thin*: its edges shared with other visible
    faces are not sampled (they cannot be told from the thin face's silhouette). 0 disables."""
    silhouette_lookahead_deg: float = 10.0
    """A hidden face seen up to this angle beyond grazing (90 deg) offers an alternative
    silhouette line to its edge with the visible face (see ``edges.association``); makes
    the pose estimation continuous when a face turns into view. 0 disables."""
    near_z: float = 0.01
    """Near clipping plane (m)."""
    rgb: bool = True
    """Colour images are RGB (MuJoCo); set False for OpenCV BGR images."""
    backend: str = "numba"
    """The hot path (sites, moving-edge search, association, VVS, scoring): ``"numba"``, the
    compiled kernels of ``edges.compiled``, one call per moving-edge pass
    (``edges.compiled_attempt``; ``naograsp bench``'s mbt ``tracker_frame_ms`` 0.22 ms against
    0.50 ms for the kernels called one by one, issue 23); ``"numpy"``, the readable vectorised
    reference they are tested against (``tests/test_edge_compiled.py``,
    ``tests/test_edge_fused.py``). Falls back to numpy when numba is not installed."""

    # Virtual visual servoing.
    max_iterations: int = 10
    """Gauss-Newton / IRLS iterations per moving-edge pass."""
    gain: float = 1.0
    """lambda in cMo <- exp(-lambda v) cMo (1 = plain Gauss-Newton)."""
    convergence_eps: float = 1e-6
    """Stop iterating when ||twist|| (m, rad) falls below this."""
    min_sigma_px: float = 0.3
    """Floor on the robust scale (px), so that sub-pixel noise is not treated as outliers."""
    me_passes: int = 1
    """Moving-edge searches per frame (search, VVS, search again from the new pose, ...)."""
    predict: bool = False
    """Start each frame from a constant-velocity prediction instead of the last pose."""

    # Failure tests.
    good_weight: float = 0.5
    """A site is good if an edge was found and its final Tukey weight exceeds this."""
    min_good_fraction: float = 0.5
    """Fail when good sites / sampled sites is below this."""
    min_good_sites: int = 12
    """Fail when fewer good sites."""
    max_residual_px: float = 1.5
    """Fail when the robust RMS point-to-line residual (px) exceeds this."""
    max_jump_m: float = 0.03
    """Fail when the pose moved by more than this (m) in one frame."""
    max_jump_deg: float = 20.0
    """Fail when the pose rotated by more than this (deg) in one frame."""

    # Re-initialisation from the last poses.
    history: int = 10
    """Number of accepted poses remembered."""
    reinit_search_scale: float = 1.5
    """Search range multiplier for re-initialisation attempts."""
    reinit_passes: int = 3
    """Moving-edge passes per re-initialisation candidate."""
    reinit_min_good_fraction: float = 0.6
    """Stricter good-site fraction required to accept a re-initialisation."""
    max_reinit_candidates: int = 3
    """Candidates tried per frame: last pose, constant-velocity prediction, older poses."""
    max_extrapolation_frames: int = 5
    """Cap on the number of frames the constant-velocity prediction extrapolates over."""
    min_candidate_separation: tuple[float, float] = (0.002, 1.0)
    """Candidates closer than (m, deg) to an already listed one are skipped."""

    def __post_init__(self) -> None:
        if self.backend not in ("numba", "numpy"):
            raise ValueError(
                f"TrackerConfig.backend must be 'numba' or 'numpy', not {self.backend!r}"
            )

"""Every published figure of the two papers that naograsp uses, once, with where it is printed.

Paper 000: *Vision-based grasping of objects from a table using the humanoid robot Nao*.
Paper 001: *Error Regulation Strategies for Model Based Visual Servoing Tasks: Application to
Autonomous Object Grasping with Nao Robot*. Everything that compares our results with the papers
(the studies' summaries, the figures, the report, the command line) imports these; nothing else
writes them down. Plain data: this module imports nothing.
"""

from __future__ import annotations

# --- paper 000 -----------------------------------------------------------------------------

# Summary and Conclusion (the experiment of Fig. 1(c)): "In 50 experiments, we achieved 37
# successful grasps (74%)", the cube placed by hand at various positions.
PAPER000_GRASPS = 50
PAPER000_SUCCESSES = 37

# "Parallel planes recovered from joint sensor readings": the angle between the ground plane's
# normal and the table plane computed from the feet, "4.8° ± 1.6°" (mean ± standard deviation).
PAPER000_TABLE_NORMAL_DEG = 4.8
PAPER000_TABLE_NORMAL_STD_DEG = 1.6

# --- paper 001 -----------------------------------------------------------------------------

# Table I, "Initial conditions and parameters values", as printed: e0, e_inf, e_lim of each task
# (m, the visibility task's printed in m too: read as normalised image units, see
# configs/mbt.toml), the angular parts of the arm tasks (deg) and the gain λ (eq. 4) = λ0 (eqs. 5,
# 7). e0/e_inf/e_lim are norms of the error the gain law is scheduled on; the arm tasks' angular
# parts (180° / 15°, 15° / 3°) do not enter eq. 6/7.
TABLE1: dict[str, dict[str, float]] = {
    "visibility": dict(e0=0.3, e_inf=0.005, e_lim=0.05, lam0=0.02),
    "pregrasp": dict(e0=0.25, e0_deg=180.0, e_inf=0.005, e_inf_deg=15.0, e_lim=0.05, lam0=1.2),
    "grasp": dict(e0=0.005, e0_deg=15.0, e_inf=0.001, e_inf_deg=3.0, e_lim=0.005, lam0=1.2),
}

# Table II, "Average convergence time (in seconds) and improvement (in percent) over the classical
# method": (mean time in s, improvement over eq. 4 in %) per (task, strategy); case (4) is the
# exponential law, (5) the switching one, (7) the adaptive one.
TABLE2: dict[tuple[str, str], tuple[float, float | None]] = {
    ("visibility", "exponential"): (26.3, None),
    ("visibility", "switching"): (15.56, 40.1),
    ("visibility", "adaptive"): (11.74, 55.4),
    ("pregrasp", "exponential"): (10.96, None),
    ("pregrasp", "switching"): (5.43, 50.4),
    ("pregrasp", "adaptive"): (6.41, 41.5),
    ("grasp", "exponential"): (17.41, None),
    ("grasp", "switching"): (9.06, 48.0),
    ("grasp", "adaptive"): (8.26, 52.6),
}

# Sec. IV-D (Table II's runs): "The previously presented experiments have been repeated 40 times
# (for each method)".
PAPER001_RUNS_PER_STRATEGY = 40


def paper000_rate_text() -> str:
    """``"37/50 = 74 %"``."""
    return (
        f"{PAPER000_SUCCESSES}/{PAPER000_GRASPS} = "
        f"{100 * PAPER000_SUCCESSES / PAPER000_GRASPS:.0f} %"
    )


def paper000_table_normal_text(unit: str = "°") -> str:
    """``"4.8° ± 1.6°"`` (``unit=" deg"``: ``"4.8 deg ± 1.6 deg"``)."""
    return f"{PAPER000_TABLE_NORMAL_DEG}{unit} ± {PAPER000_TABLE_NORMAL_STD_DEG}{unit}"

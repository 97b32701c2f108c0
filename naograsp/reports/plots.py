"""Error curves: a trial's (`trial_error_figure`, error.png), and paper 001's Fig. 5 (error
components per strategy and task) and Fig. 1 (visibility error norm and gain λ per strategy) from
the reproduction's example traces. Every axis says its unit: time in s, the virtual-thumb error
in px, the visibility error in normalised image units, arm translation errors in m and yaw errors
in deg."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from naograsp.reports.files import save_figure  # noqa: E402

TIME_LABEL = "time (s)"
# (key, title, y-axis label, columns on that axis, yaw column in rad drawn in deg on a twin axis)
ERROR_GROUPS: list[tuple[str, str, str, list[str], str | None]] = [
    ("virtual-thumb", "virtual thumb error", "image error (px)", ["e_u", "e_v", "e_norm"], None),
    (
        "visibility",
        "visibility error",
        "image error (normalised image units)",
        ["vis_ex", "vis_ey", "vis_norm"],
        None,
    ),
    (
        "pregrasp",
        "pre-grasp error",
        "translation error (m)",
        ["pre_ex", "pre_ey", "pre_ez"],
        "pre_eyaw",
    ),
    (
        "grasp",
        "grasp error",
        "translation error (m)",
        ["grasp_ex", "grasp_ey", "grasp_ez"],
        "grasp_eyaw",
    ),
]
YAW_LABEL = "yaw error (deg)"


def _present(trace: pd.DataFrame, group) -> bool:
    _, _, _, cols, yaw = group
    return any(c in trace for c in cols) or (yaw is not None and yaw in trace)


def draw_error_group(ax, trace: pd.DataFrame, group) -> None:
    """One task's error components against time on `ax` (and the yaw, in degrees, on a twin
    axis), axes labelled with their units."""
    _, _, ylabel, cols, yaw = group
    t = trace["t"] if "t" in trace else pd.Series(np.arange(len(trace)), dtype=float)
    lines = []
    for c in cols:
        if c in trace:
            m = trace[c].notna()
            lines += ax.plot(t[m], trace[c][m], label=c.split("_", 1)[1])
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel(TIME_LABEL, fontsize=8)
    ax.grid(alpha=0.3)
    if yaw is not None:
        ax2 = ax.twinx()
        if yaw in trace:
            m = trace[yaw].notna()
            lines += ax2.plot(
                t[m], np.degrees(trace[yaw][m].astype(float)), "k--", lw=1, label="yaw (right axis)"
            )
        ax2.set_ylabel(YAW_LABEL, fontsize=8)
    if lines:
        ax.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=6)


def trial_error_figure(trace: pd.DataFrame, title: str = ""):
    """Error components over time, one panel per task/feature group found in the trace (None if
    the trace has none)."""
    present = [g for g in ERROR_GROUPS if _present(trace, g)]
    if not present:
        return None
    fig, axes = plt.subplots(
        len(present), 1, figsize=(7, 2.5 * len(present)), sharex=True, squeeze=False
    )
    for ax, group in zip(axes[:, 0], present, strict=True):
        draw_error_group(ax, trace, group)
        ax.set_title(group[1], fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_trial_error(trace: pd.DataFrame, path: Path, title: str = "") -> None:
    fig = trial_error_figure(trace, title)
    if fig is None:
        return
    save_figure(fig, path, dpi=110)


# ------------------------------------------------------------------------------ Fig. 1, Fig. 5

FIG5_GROUPS = [g for g in ERROR_GROUPS if g[0] != "virtual-thumb"]


def error_curves_figure(traces: dict[str, pd.DataFrame]):
    """Fig. 5: error components over time, one column per strategy, one row per task; every axis
    with its unit (time s; visibility normalised image units; translation m; yaw deg)."""
    fig, axes = plt.subplots(
        len(FIG5_GROUPS), len(traces), figsize=(4.6 * len(traces), 8), squeeze=False
    )
    for j, (name, tr) in enumerate(traces.items()):
        for i, group in enumerate(FIG5_GROUPS):
            ax = axes[i, j]
            draw_error_group(ax, tr, group)
            ax.set_title(f"{name}: {group[1]}", fontsize=9)
    fig.tight_layout()
    return fig


def plot_error_curves(traces: dict[str, pd.DataFrame], path: Path) -> None:
    fig = error_curves_figure(traces)
    save_figure(fig, path, dpi=110)


def plot_gain_curves(traces: dict[str, pd.DataFrame], path: Path) -> None:
    """Fig. 1: visibility error norm and gain λ over time for the three strategies."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    for name, tr in traces.items():
        if "vis_norm" in tr:
            a1.plot(tr["t"], tr["vis_norm"], label=name)
        if "vis_lam" in tr:
            a2.plot(tr["t"], tr["vis_lam"], label=name)
    a1.set_ylabel("visibility ‖e‖ (normalised image units)")
    a2.set_ylabel("gain λ (1/s)")
    a1.set_xlabel("time (s)")
    a2.set_xlabel("time (s)")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend()
    fig.tight_layout()
    save_figure(fig, path, dpi=110)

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
    ("servo", "virtual thumb error", "image error (px)", ["e_u", "e_v", "e_norm"], None),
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
# The error norm: wide and pale, drawn first, so that a component equal to it (the virtual
# thumb's u when v is small) stays visible on top of it.
NORM_STYLE = dict(color="0.6", lw=3.5, alpha=0.6, zorder=1)
# The phases after the grasp closed the hand: the cube moves with the hand, so the image errors
# of the servo no longer converge (the visibility error climbs back while the arm lifts).
AFTER_GRASP_PHASES = ("close", "lift")
AFTER_GRASP_LABEL = "after the grasp (the cube moves with the hand)"
AFTER_GRASP_STYLE = dict(color="0.85", alpha=0.6, lw=0, zorder=0, label=AFTER_GRASP_LABEL)


def after_grasp_start(trace: pd.DataFrame) -> float | None:
    """Time of the first trace row in a phase after the grasp (``AFTER_GRASP_PHASES``), None
    without one."""
    if "phase" not in trace or "t" not in trace:
        return None
    t = trace["t"][trace["phase"].isin(AFTER_GRASP_PHASES)]
    return float(t.min()) if len(t) else None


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
            style = NORM_STYLE if c.endswith("_norm") else {}  # under the components, not over
            lines += ax.plot(t[m], trace[c][m], label=c.split("_", 1)[1], **style)
    have = [c for c in cols if c in trace]
    logged = trace[trace[have].notna().any(axis=1)] if have else trace.iloc[:0]
    after = after_grasp_start(logged)  # only where this task's errors go on after the grasp
    if after is not None:
        lines.append(ax.axvspan(after, float(logged["t"].max()), **AFTER_GRASP_STYLE))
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

FIG5_TASKS = ("visibility", "pregrasp", "grasp")  # paper 001's three tasks (Fig. 5's rows)
FIG5_GROUPS = [g for g in ERROR_GROUPS if g[0] in FIG5_TASKS]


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


GAIN_CURVES_TITLE = "visibility task: error norm and gain λ per strategy (paper 001, Fig. 1)"


def gain_curves_figure(traces: dict[str, pd.DataFrame]):
    """Fig. 1: visibility error norm and gain λ over time for the three strategies, with the time
    each trial's hand began to close (after it the cube moves with the hand)."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.4), sharex=True)
    for name, tr in traces.items():
        line = None
        if "vis_norm" in tr:
            (line,) = a1.plot(tr["t"], tr["vis_norm"], label=name)
        if "vis_lam" in tr:
            a2.plot(tr["t"], tr["vis_lam"], label=name)
        after = after_grasp_start(tr)
        if after is not None:
            color = line.get_color() if line is not None else "0.4"
            for a in (a1, a2):
                a.axvline(after, color=color, ls=":", lw=1)
    if any(after_grasp_start(tr) is not None for tr in traces.values()):
        a1.plot([], [], color="0.4", ls=":", lw=1, label="hand closes (then the cube moves)")
    a1.set_ylabel("visibility ‖e‖\n(normalised image units)")
    a2.set_ylabel("gain λ (1/s)")
    a1.set_xlabel("time (s)")
    a2.set_xlabel("time (s)")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(GAIN_CURVES_TITLE, fontsize=10)
    fig.tight_layout()
    return fig


def plot_gain_curves(traces: dict[str, pd.DataFrame], path: Path) -> None:
    save_figure(gain_curves_figure(traces), path, dpi=110)

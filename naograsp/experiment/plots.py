"""Figures: per-trial error curves (and the campaign figures in `report`)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def plot_trial_error(trace: pd.DataFrame, path: Path, title: str = "") -> None:
    """Error components over time, one panel per task/feature group found in the trace."""
    groups = [
        ("virtual thumb error (px)", ["e_u", "e_v", "e_norm"]),
        ("visibility error (normalised)", ["vis_ex", "vis_ey", "vis_norm"]),
        ("pre-grasp error", ["pre_ex", "pre_ey", "pre_ez", "pre_eyaw"]),
        ("grasp error", ["grasp_ex", "grasp_ey", "grasp_ez", "grasp_eyaw"]),
    ]
    present = [(t, [c for c in cols if c in trace]) for t, cols in groups]
    present = [(t, cols) for t, cols in present if cols]
    if not present:
        return
    fig, axes = plt.subplots(
        len(present), 1, figsize=(7, 2.4 * len(present)), sharex=True, squeeze=False
    )
    for ax, (label, cols) in zip(axes[:, 0], present, strict=True):
        for c in cols:
            ax.plot(trace["t"], trace[c], label=c)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

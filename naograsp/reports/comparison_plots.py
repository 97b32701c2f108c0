"""The method comparison's figures: one success-map panel per method, the time to grasp per
method, the outcomes per method."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from naograsp.experiment.compare_methods import pair_trials  # noqa: E402
from naograsp.experiment.records import outcome_order  # noqa: E402
from naograsp.experiment.workspace import SweepGeometry, shoulder_xy  # noqa: E402
from naograsp.reports.files import save_figure  # noqa: E402
from naograsp.reports.success_map import OUTCOME_STYLE, draw_success_map  # noqa: E402


def plot_success_maps(df, methods, path: Path, geometry: SweepGeometry, reach, res) -> None:
    """One success-map panel per method, the same cubes on each, the arm's reach boundary;
    `geometry`: the comparison's footprint and region (the virtual-thumb method's view)."""
    footprint, region, shoulder = geometry.footprint, geometry.region, shoulder_xy()
    n = len(methods)
    fig, axes = plt.subplots(1, n, figsize=(5.0 * n, 5.0), squeeze=False)
    for ax, m in zip(axes[0], methods, strict=True):
        handles = draw_success_map(ax, df[df["method"] == m], footprint, region, shoulder, reach)
        s = res["per_method"][m]
        ax.set_title(f"{m}: {s['k']}/{s['n']} ({100 * s['success_rate']:.0f} %)", fontsize=9)
        ax.legend(
            handles=handles,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.13),
            fontsize=5.5,
            ncol=2,
        )
    fig.suptitle(
        "same cubes, same seeds for every method; field of view and sampled region of the "
        "virtual-thumb method's view; reach: level-hand kinematics",
        fontsize=8,
    )
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.97))
    save_figure(fig, path, dpi=110, bbox_inches="tight")


def plot_grasp_times(res, df, methods, path: Path) -> None:
    """Time to grasp of the successful trials per method: box and points."""
    wide = pair_trials(df, methods)
    fig, ax = plt.subplots(figsize=(1.6 + 1.6 * len(methods), 4.0))
    data, labels = [], []
    for m in methods:
        ok = wide[f"success.{m}"].to_numpy(bool)
        t = wide[f"grasp_time_s.{m}"].to_numpy(float)[ok]
        data.append(t[np.isfinite(t)])
        labels.append(f"{m}\n(n = {len(data[-1])})")
    pos = np.arange(1, len(methods) + 1)
    have = [i for i, d in enumerate(data) if len(d)]
    if have:
        ax.boxplot([data[i] for i in have], positions=pos[have], widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)  # jitter only
    for i, d in enumerate(data):
        ax.scatter(pos[i] + rng.uniform(-0.12, 0.12, len(d)), d, s=12, alpha=0.7, zorder=3)
    ax.set_xticks(pos, labels, fontsize=8)
    ax.set_ylabel("time to grasp: trial start to lift start (s)")
    ax.set_title("time to grasp, successful trials", fontsize=9)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def plot_outcomes(res, path: Path) -> None:
    """Outcome counts per method (stacked bars)."""
    methods = res["methods"]
    per = res["per_method"]
    outcomes = outcome_order(o for m in methods for o in per[m]["outcome_counts"])
    fig, ax = plt.subplots(figsize=(1.6 + 1.6 * len(methods), 4.0))
    bottom = np.zeros(len(methods))
    for o in outcomes:
        v = np.array([per[m]["outcome_counts"].get(o, 0) for m in methods], dtype=float)
        color = OUTCOME_STYLE.get(o, {}).get("color", "#17becf")
        ax.bar(range(len(methods)), v, bottom=bottom, color=color, label=o, edgecolor="k", lw=0.4)
        bottom += v
    ax.set_xticks(range(len(methods)), methods, fontsize=8)
    ax.set_ylabel("trials")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_title("outcomes per method (same cubes)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    save_figure(fig, path, dpi=110, bbox_inches="tight")

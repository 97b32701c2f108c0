"""The success map of a sweep (paper 000, Fig. 1(c)): one marker per cube position and outcome,
the bottom camera's field of view, the sampled region, distance rings around the shoulder and the
arm's reach boundary."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from naograsp.experiment.config import NaograspConfig  # noqa: E402
from naograsp.experiment.records import cube_positions  # noqa: E402
from naograsp.experiment.workspace import SweepGeometry, shoulder_xy, sweep_geometry  # noqa: E402
from naograsp.paper_reference import PAPER000_GRASPS, PAPER000_SUCCESSES  # noqa: E402
from naograsp.reports.files import save_figure  # noqa: E402

Reach = tuple[np.ndarray, np.ndarray, np.ndarray]  # (xs, ys, mask): see `success_map_figure`

# One marker and colour per outcome (methods.base.OUTCOMES), so that e.g. `unreachable` (the
# method declared the cube out of reach) and `missed` (the hand closed without holding it) can be
# told apart; yellow is paper 000's "occasional failure": repeats at one position that disagree.
OUTCOME_STYLE: dict[str, dict[str, Any]] = {
    "success": dict(marker="o", color="#2ca02c", label="success"),
    "missed": dict(marker="X", color="#d62728", label="missed (closed, cube not held)"),
    "dropped": dict(marker="v", color="#ff7f0e", label="dropped (lifted, then lost)"),
    "unreachable": dict(marker="s", color="#7f7f7f", label="unreachable (declared by the method)"),
    "lost_target": dict(marker="D", color="#9467bd", label="lost target"),
    "timeout": dict(marker="P", color="#8c564b", label="timeout"),
    "sim_error": dict(marker="*", color="#000000", label="simulation error"),
}
MIXED_STYLE = dict(marker="o", color="#ffbf00", label="mixed: repeats disagree (k/n succeeded)")
OTHER_STYLE = dict(marker="h", color="#17becf", label="other outcome")
REACH_LABEL = "arm reach (kinematics)"
REACHABLE_LABEL = "reachable side of the boundary (hatched)"
REACH_COLOR = "#1f3b99"
RING_STEP_M = 0.05  # distance rings around the shoulder: the report's distance bins


def position_classes(df: pd.DataFrame) -> pd.DataFrame:
    """One row per cube position: x, y, n, k (successes) and `style`, the key of the marker the
    map draws: the outcome when every repeat agrees, "mixed" when some but not all succeeded,
    else the most frequent failure outcome."""
    xy = cube_positions(df)
    d = pd.DataFrame(
        {
            "x": xy[:, 0],
            "y": xy[:, 1],
            "outcome": df["outcome"].fillna("missing").astype(str).to_numpy(),
            "ok": df["success"].astype(bool).to_numpy(),
        }
    )
    rows = []
    order = list(OUTCOME_STYLE)
    for (x, y), g in d.groupby(["x", "y"], sort=True):
        n, k = len(g), int(g["ok"].sum())
        if 0 < k < n:
            style = "mixed"
        else:
            vc = g["outcome"].value_counts()
            top = vc[vc == vc.max()].index
            style = sorted(top, key=lambda o: order.index(o) if o in order else len(order))[0]
        rows.append(dict(x=x, y=y, n=n, k=k, style=style))
    return pd.DataFrame(rows, columns=["x", "y", "n", "k", "style"])


def _style(key: str) -> dict[str, Any]:
    if key == "mixed":
        return MIXED_STYLE
    return OUTCOME_STYLE.get(key, {**OTHER_STYLE, "label": f"{key}"})


def success_map_figure(
    df: pd.DataFrame,
    cfg=None,
    reach: Reach | None = None,
    footprint: np.ndarray | None = None,
    region: np.ndarray | None = None,
    shoulder: tuple[float, float] | None = None,
):
    """Top view of a sweep: one marker per cube position and outcome (legend), the bottom
    camera's field of view at the start posture, the sampled region, distance rings around the
    right shoulder and, if given, the arm's reach boundary.

    `reach` = (xs, ys, mask): mask[i, j] is True where a cube at (xs[j], ys[i]) is reachable; its
    boundary is drawn as the contour "arm reach (kinematics)". `footprint`/`region`/`shoulder`
    default to what `cfg` and the kinematics give (`sweep_geometry`: one simulated world).
    Returns the matplotlib figure."""
    if footprint is None or region is None:
        g = sweep_geometry(cfg if cfg is not None else NaograspConfig())
        footprint = g.footprint if footprint is None else footprint
        region = g.region if region is None else region
    if shoulder is None:
        shoulder = shoulder_xy()
    fig, ax = plt.subplots(figsize=(9.5, 6.2))
    handles = draw_success_map(ax, df, footprint, region, shoulder, reach)
    k, n = int(df["success"].astype(bool).sum()), len(df)
    k0, n0 = PAPER000_SUCCESSES, PAPER000_GRASPS
    paper = f"{k0}/{n0} ({100 * k0 / n0:.0f} %)"
    method, realism = _sweep_label(df, cfg)
    ax.set_title(
        f"success map, {method}, {realism} realism: {k}/{n} ({100 * k / max(n, 1):.0f} %) — "
        f"paper 000: {paper}",
        fontsize=10,
    )
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(1.02, 1.0),
        fontsize=7,
        title="markers: one per cube position",
        title_fontsize=7,
    )
    fig.tight_layout()
    return fig


def _sweep_label(df: pd.DataFrame, cfg) -> tuple[str, str]:
    """The method and the realism of a sweep's trials (their records' columns, else ``cfg``'s), so
    that two maps can be told apart as pictures; several values are joined with '+'."""
    out = []
    for col in ("method", "realism"):
        vals = sorted(df[col].dropna().astype(str).unique()) if col in df else []
        if not vals and cfg is not None:
            vals = [str(getattr(cfg.trial, col))]
        out.append("+".join(vals) or "?")
    return out[0], out[1]


def draw_success_map(
    ax,
    df: pd.DataFrame,
    footprint: np.ndarray,
    region: np.ndarray,
    shoulder: tuple[float, float],
    reach: Reach | None = None,
) -> list:
    """The success map's content on the axes `ax` (see `success_map_figure`); returns the legend
    handles (title and legend are the caller's)."""
    # The plot's horizontal axis is y (left is left, as seen from behind the robot), vertical x.
    _draw_table_and_view(ax, footprint, region)
    _draw_robot(ax, shoulder)
    handles_extra = _draw_reach(ax, reach) if reach is not None else []
    _draw_positions(ax, df)
    ax.set_xlabel("y in F_n (m, positive = robot's left)")
    ax.set_ylabel("x in F_n (m, positive = forward)")
    ax.set_aspect("equal")
    ax.set_xlim(0.2, -0.35)  # reversed: the robot's left on the left of the picture
    ax.set_ylim(-0.25, 0.25)
    ax.grid(alpha=0.3)
    h, _ = ax.get_legend_handles_labels()
    return h + handles_extra


def _draw_table_and_view(ax, footprint: np.ndarray, region: np.ndarray) -> None:
    """The table top, the camera's field of view on it and the sampled region (dashed)."""
    x0, x1, y0, y1 = (-0.09, 0.22, -0.30, 0.30)
    ax.add_patch(
        plt.Rectangle((y0, x0), y1 - y0, x1 - x0, color="#d9c4a0", alpha=0.5, label="table top")
    )
    fp = np.asarray(footprint)
    ax.fill(fp[:, 1], fp[:, 0], color="#4f8fd6", alpha=0.18, label="bottom camera field of view")
    reg = np.asarray(region)
    ax.plot(
        np.r_[reg[:, 1], reg[:1, 1]],
        np.r_[reg[:, 0], reg[:1, 0]],
        "--",
        color="#4f8fd6",
        lw=1,
        label="sampled region",
    )


def _draw_robot(ax, shoulder: tuple[float, float]) -> None:
    """A top-view sketch of the torso and feet, the right shoulder and distance rings around it."""
    ax.add_patch(
        plt.Rectangle(
            (-0.06, -0.21),
            0.12,
            0.09,
            fill=False,
            lw=1.5,
            ec="k",
            label="robot sketch: torso, feet (under the table)",
        )
    )
    for fy in (-0.129, 0.129):
        ax.add_patch(plt.Rectangle((fy - 0.04, -0.03), 0.08, 0.12, fill=False, lw=1, ec="k"))
    sx, sy = shoulder
    ax.plot([sy], [sx], "k^", ms=7, label="right shoulder")
    th = np.linspace(0, 2 * np.pi, 200)
    for i, r in enumerate(np.arange(2, 8) * RING_STEP_M):
        ax.plot(
            sy + r * np.sin(th),
            sx + r * np.cos(th),
            ":",
            color="0.45",
            lw=0.7,
            label=f"distance from shoulder, {100 * RING_STEP_M:.0f} cm rings" if i == 0 else None,
        )
        ax.annotate(f"{r:.2f} m", (sy - r * 0.72, sx + r * 0.69), fontsize=6, color="0.35")


def _draw_reach(ax, reach: Reach) -> list:
    """The reach boundary (a contour of the mask); its legend handle."""
    xs, ys, mask = (np.asarray(a) for a in reach)
    m = mask.astype(float)
    if m.shape != (len(ys), len(xs)):
        raise ValueError(f"reach mask shape {m.shape} != (len(ys), len(xs)) = {(len(ys), len(xs))}")
    if 0.0 < m.mean() < 1.0:
        # contour(X, Y, Z): Z[row, col] at (X[col], Y[row]); plot X is y and plot Y is x
        ax.contour(ys, xs, m.T, levels=[0.5], colors=REACH_COLOR, linewidths=1.6)
        # the reachable side hatched, so that the line says which side is which
        filled = ax.contourf(ys, xs, m.T, levels=[0.5, 1.5], colors="none", hatches=["//"])
        filled.set_edgecolor(REACH_COLOR)
        filled.set_linewidth(0.0)
    return [
        Line2D([], [], color=REACH_COLOR, lw=1.6, label=REACH_LABEL),
        Patch(
            facecolor="none",
            edgecolor=REACH_COLOR,
            hatch="//",
            lw=0,
            alpha=0.45,
            label=REACHABLE_LABEL,
        ),
    ]


def _draw_positions(ax, df: pd.DataFrame) -> None:
    """One marker per cube position, styled by its outcome (`position_classes`); "mixed"
    positions labelled with k/n."""
    pc = position_classes(df)
    order = [*OUTCOME_STYLE, "mixed"]
    keys = sorted(pc["style"].unique(), key=lambda o: order.index(o) if o in order else len(order))
    for key in keys:
        sub = pc[pc["style"] == key]
        st = _style(key)
        ax.scatter(
            sub["y"],
            sub["x"],
            marker=st["marker"],
            c=st["color"],
            s=70,
            edgecolors="k",
            linewidths=0.5,
            zorder=3,
            label=f"{st['label']} ({len(sub)})",
        )
        if key == "mixed":
            for _, r in sub.iterrows():
                ax.annotate(
                    f"{r['k']}/{r['n']}",
                    (r["y"], r["x"]),
                    fontsize=6,
                    xytext=(4, 4),
                    textcoords="offset points",
                )


def plot_success_map(
    df: pd.DataFrame,
    path: Path,
    cfg=None,
    reach: Reach | None = None,
    geometry: SweepGeometry | None = None,
) -> None:
    """Write the success map (see `success_map_figure`) to `path`; `geometry`: the sweep's
    footprint and region if already computed."""
    fp, region = (geometry.footprint, geometry.region) if geometry is not None else (None, None)
    fig = success_map_figure(df, cfg, reach=reach, footprint=fp, region=region)
    save_figure(fig, path, dpi=120, bbox_inches="tight")  # the legend sits outside the axes

"""Campaign figures and tables: the success map (paper 000, Fig. 1(c)) and Table II, Fig. 1 and
Fig. 5 of paper 001."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from naograsp.campaign.stats import improvement_interval  # noqa: E402
from naograsp.experiment.plots import ERROR_GROUPS, draw_error_group  # noqa: E402

# ------------------------------------------------------------------------------ success map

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
RING_STEP_M = 0.05  # distance rings around the shoulder: the report's distance bins


def _xy(v):
    if isinstance(v, str):
        v = json.loads(v) if v.strip().startswith("[") else [float(t) for t in v.split(",")]
    return float(v[0]), float(v[1])


def cube_positions(df: pd.DataFrame) -> np.ndarray:
    """(n, 2) cube positions (x, y) in F_n of a trials table (`cube_xy` as JSON text or a list)."""
    if "cube_xy" in df:
        return np.array([_xy(v) for v in df["cube_xy"]], dtype=float).reshape(-1, 2)
    return df[["cube_xy.0", "cube_xy.1"]].to_numpy(dtype=float)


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
    reach: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    footprint: np.ndarray | None = None,
    region: np.ndarray | None = None,
    shoulder: tuple[float, float] | None = None,
):
    """Top view of a sweep: one marker per cube position and outcome (legend), the bottom
    camera's field of view at the start posture, the sampled region, distance rings around the
    right shoulder and, if given, the arm's reach boundary.

    `reach` = (xs, ys, mask): mask[i, j] is True where a cube at (xs[j], ys[i]) is reachable; its
    boundary is drawn as the contour "arm reach (kinematics)". `footprint`/`region`/`shoulder`
    default to what `cfg` and the kinematics give. Returns the matplotlib figure."""
    if footprint is None or region is None:
        from naograsp.experiment.config import NaograspConfig, campaign_region, method_head_pose
        from naograsp.experiment.workspace import camera_footprint

        cfg = cfg if cfg is not None else NaograspConfig()
        if footprint is None:
            footprint = camera_footprint(cfg.scene.table_height, method_head_pose(cfg))
        if region is None:
            region = campaign_region(cfg)
    if shoulder is None:
        from naograsp.experiment.workspace import shoulder_xy

        shoulder = shoulder_xy()
    fig, ax = plt.subplots(figsize=(9.5, 6.2))
    handles = draw_success_map(ax, df, footprint, region, shoulder, reach)
    k, n = int(df["success"].astype(bool).sum()), len(df)
    ax.set_title(f"success map: {k}/{n} ({100 * k / max(n, 1):.0f} %) — paper 000: 37/50 (74 %)")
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


def draw_success_map(
    ax,
    df: pd.DataFrame,
    footprint: np.ndarray,
    region: np.ndarray,
    shoulder: tuple[float, float],
    reach: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> list:
    """The success map's content on the axes `ax` (see `success_map_figure`); returns the legend
    handles (title and legend are the caller's)."""
    # The plot's horizontal axis is y (left is left, as seen from behind the robot), vertical x.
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
    # robot sketch (top view): torso box and feet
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
    handles_extra = []
    if reach is not None:
        xs, ys, mask = (np.asarray(a) for a in reach)
        m = mask.astype(float)
        if m.shape != (len(ys), len(xs)):
            raise ValueError(
                f"reach mask shape {m.shape} != (len(ys), len(xs)) = {(len(ys), len(xs))}"
            )
        if 0.0 < m.mean() < 1.0:
            # contour(X, Y, Z): Z[row, col] at (X[col], Y[row]); plot X is y and plot Y is x
            ax.contour(ys, xs, m.T, levels=[0.5], colors="#1f3b99", linewidths=1.6)
        handles_extra.append(Line2D([], [], color="#1f3b99", lw=1.6, label=REACH_LABEL))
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
    ax.set_xlabel("y in F_n (m, positive = robot's left)")
    ax.set_ylabel("x in F_n (m, positive = forward)")
    ax.set_aspect("equal")
    ax.set_xlim(0.2, -0.35)  # reversed: the robot's left on the left of the picture
    ax.set_ylim(-0.25, 0.25)
    ax.grid(alpha=0.3)
    h, _ = ax.get_legend_handles_labels()
    return h + handles_extra


def plot_success_map(
    df: pd.DataFrame,
    path: Path,
    cfg=None,
    reach: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> None:
    """Write the success map (see `success_map_figure`) to `path`."""
    fig = success_map_figure(df, cfg, reach=reach)
    fig.savefig(path, dpi=120, bbox_inches="tight")  # the legend sits outside the axes
    plt.close(fig)


# ------------------------------------------------------------------------------ Table II

# Table I of paper 001 as printed. e0/e_inf/e_lim are norms of the error the gain law is
# scheduled on (below); the arm tasks' angular parts (180° / 15°, 15° / 3°) do not enter eq. 6/7.
TABLE1 = {
    "visibility": dict(e0=0.3, e_inf=0.005, e_lim=0.05, lam0=0.02),
    "pregrasp": dict(e0=0.25, e0_deg=180.0, e_inf=0.005, e_inf_deg=15.0, e_lim=0.05, lam0=1.2),
    "grasp": dict(e0=0.005, e0_deg=15.0, e_inf=0.001, e_inf_deg=3.0, e_lim=0.005, lam0=1.2),
}
# The norm each task's gain law uses (methods.mbt: PointFeature error norm for the head,
# PoseFeature.regulation_norm = translation norm for the arm) and its unit.
GAIN_NORM = {
    "visibility": ("‖s − s*‖ of the cube centre, normalised image coordinates", ""),
    "pregrasp": ("‖t‖, translation of the gripper to the pre-grasp pose", " m"),
    "grasp": ("‖t‖, translation of the gripper to the grasp pose", " m"),
}
E0_COLUMNS = {"visibility": "visibility_e0", "pregrasp": "pregrasp_e0_m", "grasp": "grasp_e0_m"}


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def campaign_task_gains(mbt_section: dict[str, Any] | None) -> dict[str, dict[str, Any]]:
    """The `[tasks]` gain tables a campaign ran with: configs/mbt.toml with the campaign's `[mbt]`
    section (as recorded in its manifest.json) merged over it, as MbtConfig.from_dict does."""
    from naograsp.paths import CONFIGS_DIR

    base = tomllib.loads((CONFIGS_DIR / "mbt.toml").read_text())
    return _merge(base, mbt_section or {}).get("tasks", {})


def _get(c: dict[str, Any], key: str) -> float:
    return float(c[key] if key in c else c[f"{key}_m"])


def theory_times(task_cfg: dict[str, Any], e0: float) -> dict[str, float]:
    """Continuous-time convergence time (s) of each law from e0 to the task's e_inf: ln(e0/e_inf)/λ
    (eq. 4), eq. 5's two segments (whose ratio is eq. 6), the integral of eq. 7. 0 s if
    e0 <= e_inf; e0 <= e_lim runs the switching law at λ1 throughout."""
    from naograsp.control.gains import continuous_convergence_time, gain_from_task_config
    from naograsp.experiment.studies import STRATEGIES

    e_inf = _get(task_cfg, "e_inf")
    return {
        s: continuous_convergence_time(gain_from_task_config(s, task_cfg), e0, e_inf)
        for s in STRATEGIES
    }


def theory_improvement(
    task_cfg: dict[str, Any] | None, strategy: str, e0: float | None
) -> float | None:
    """100 (1 − t/t_exp) (%) from `theory_times`; None for the exponential law itself, without a
    config or e0, or when e0 <= e_inf (both laws take 0 s)."""
    if not task_cfg or strategy == "exponential" or e0 is None or not math.isfinite(e0) or e0 <= 0:
        return None
    t = theory_times(task_cfg, e0)
    if t["exponential"] <= 0.0:
        return None
    return 100.0 * (1.0 - t[strategy] / t["exponential"])


def _r(v: float | None, d: int) -> float | None:
    return None if v is None or not math.isfinite(v) else round(float(v), d)


def table2(df: pd.DataFrame, tasks, strategies, mbt_tasks_config: dict) -> pd.DataFrame:
    """Rows task × strategy: n, mean and std of the convergence time, improvement over the
    exponential law with its 95 % interval (delta method), theory (eq. 6 for switching, the
    integral of eq. 7 for adaptive, with the campaign's gains) from Table I's e0 and from the
    median e0 measured in the runs, Table II's mean time and improvement, and the two e0."""
    from naograsp.experiment.studies import PAPER_TABLE2

    rows = []
    for task in tasks:
        col = f"converge_time_s.{task}"
        c = mbt_tasks_config.get(task)
        e0_col = E0_COLUMNS.get(task)
        e0s = (
            pd.to_numeric(df[e0_col], errors="coerce").dropna()
            if e0_col in df
            else pd.Series([], dtype=float)
        )
        e0 = float(e0s.median()) if len(e0s) else None
        e0_t1 = TABLE1.get(task, {}).get("e0")
        t_t1 = theory_times(c, e0_t1) if c and e0_t1 else {}
        t_me = theory_times(c, e0) if c and e0 else {}
        base: tuple[float, float, int] | None = None
        for s in strategies:
            sub = df[df["gain"] == s]
            t = (
                pd.to_numeric(sub[col], errors="coerce").dropna()
                if col in sub
                else pd.Series([], dtype=float)
            )
            mean = float(t.mean()) if len(t) else float("nan")
            std = float(t.std(ddof=1)) if len(t) > 1 else float("nan")
            if s == "exponential":
                base = (mean, std, len(t))
            iv = (
                improvement_interval(mean, std, len(t), *base)
                if base is not None and s != "exponential"
                else None
            )
            imp = (
                100 * (1 - mean / base[0])
                if base is not None and s != "exponential" and base[0] > 0
                else None
            )
            paper = PAPER_TABLE2.get((task, s), (None, None))
            rows.append(
                dict(
                    task=task,
                    strategy=s,
                    n=int(len(t)),
                    mean_s=_r(mean, 3),
                    std_s=_r(std, 3),
                    improvement_pct=_r(imp, 1),
                    improvement_ci_low=_r(iv[1], 1) if iv else None,
                    improvement_ci_high=_r(iv[2], 1) if iv else None,
                    theory_table1_e0_pct=_r(theory_improvement(c, s, e0_t1), 1),
                    theory_our_e0_pct=_r(theory_improvement(c, s, e0), 1),
                    theory_time_table1_e0_s=_r(t_t1.get(s), 3) if t_t1 else None,
                    theory_time_our_e0_s=_r(t_me.get(s), 3) if t_me else None,
                    paper_mean_s=paper[0],
                    paper_improvement_pct=paper[1],
                    e0_table1=e0_t1,
                    e0_ours_median=_r(e0, 4),
                    e0_n=int(len(e0s)),
                )
            )
    return pd.DataFrame(rows)


def _f(v, d: int = 1, signed: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)) or pd.isna(v):
        return "–"
    return f"{v:+.{d}f}" if signed else f"{v:.{d}f}"


def table2_markdown(t2: pd.DataFrame) -> str:
    """Table II as the reader compares it: time ours / paper; improvement ours [95 % CI] / theory
    from Table I's e0 / theory from our e0 / paper."""
    rows = [
        "| task | strategy | n | mean time (s): ours / paper | improvement over eq. 4 (%): "
        "ours [95 % CI] / theory, Table I e0 / theory, our e0 / paper |",
        "|---|---|---|---|---|",
    ]
    for _, r in t2.iterrows():
        if r["strategy"] == "exponential":
            imp = "(reference)"
        else:
            ci = (
                f" [{_f(r['improvement_ci_low'])}, {_f(r['improvement_ci_high'])}]"
                if not pd.isna(r["improvement_ci_low"])
                else ""
            )
            imp = (
                f"{_f(r['improvement_pct'])}{ci} / {_f(r['theory_table1_e0_pct'])} / "
                f"{_f(r['theory_our_e0_pct'])} / {_f(r['paper_improvement_pct'])}"
            )
        rows.append(
            f"| {r['task']} | {r['strategy']} | {r['n']} | {_f(r['mean_s'], 2)} / "
            f"{_f(r['paper_mean_s'], 2)} | {imp} |"
        )
    return "\n".join(rows)


def e0_markdown(t2: pd.DataFrame) -> str:
    """Initial errors: Table I's e0 beside the median measured in the runs, per task."""
    rows = [
        "| task | error norm the gain law uses | Table I e0 | our e0 (median over runs) | ours / Table I |",
        "|---|---|---|---|---|",
    ]
    for task, g in t2.groupby("task", sort=False):
        r = g.iloc[0]
        name, unit = GAIN_NORM.get(task, ("?", ""))
        ratio = (
            r["e0_ours_median"] / r["e0_table1"]
            if not pd.isna(r["e0_ours_median"]) and r["e0_table1"]
            else None
        )
        rows.append(
            f"| {task} | {name} | {_f(r['e0_table1'], 3)}{unit} | "
            f"{_f(r['e0_ours_median'], 3)}{unit} (n = {r['e0_n']}) | {_f(ratio, 2)} |"
        )
    return "\n".join(rows)


TABLE2_FOOTNOTE = (
    "Theory: eq. 6 (switching) and the integral of eq. 7 (adaptive) over the exponential law's "
    "ln(e0/e_inf)/λ, continuous time, with the campaign's gains (configs/mbt.toml with the "
    "campaign's `[mbt]` section from manifest.json) and e_inf, e_lim of each task; once from Table "
    "I's e0 and once from the median e0 measured in our runs. Eq. 6 and 7 are about the norm the "
    "gain is scheduled on: for the visibility task the image-error norm (normalised coordinates), "
    "for pre-grasp and grasp the translation norm ‖t‖ in metres; the orientation part of Table I's "
    "e0 (180° and 15°) does not enter them (a measured arm task converges when both ‖t‖ ≤ e_inf "
    "and the yaw ≤ e_inf_deg). With e0 ≤ e_lim the switching law runs at λ1 from the start (t1/tf "
    "= λ0/λ1); with e0 ≤ e_inf both laws take 0 s and there is no theory (–). The 95 % interval of "
    "our improvement is the delta-method interval of 1 − mean/mean_exp; n counts the runs whose task "
    "converged."
)


def write_gain_outputs(
    df: pd.DataFrame, out: Path, tasks, strategies, mbt_section: dict[str, Any] | None = None
) -> pd.DataFrame:
    """table2.csv / table2.md (and runs.csv) of a compare-gains campaign in `out`. The theory uses
    the campaign's own gains: `mbt_section`, else the `[mbt]` section of out/manifest.json."""
    if mbt_section is None:
        try:
            mbt_section = json.loads((out / "manifest.json").read_text())["config"].get("mbt", {})
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            mbt_section = {}
    t2 = table2(df, tasks, strategies, campaign_task_gains(mbt_section))
    t2.to_csv(out / "table2.csv", index=False)
    (out / "table2.md").write_text(
        table2_markdown(t2) + "\n\n" + e0_markdown(t2) + "\n\n" + TABLE2_FOOTNOTE + "\n"
    )
    df.to_csv(out / "runs.csv", index=False)
    return t2


def markdown_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        rows.append("| " + " | ".join("" if pd.isna(r[c]) else str(r[c]) for c in cols) + " |")
    return "\n".join(rows)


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
    fig.savefig(path, dpi=110)
    plt.close(fig)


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
    fig.savefig(path, dpi=110)
    plt.close(fig)

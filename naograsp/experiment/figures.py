"""Campaign figures and tables: the success map (paper 000, Fig. 1(c)) and Table II, Fig. 1 and
Fig. 5 of paper 001."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from naograsp.control.gains import switching_time_ratio  # noqa: E402


def plot_success_map(df: pd.DataFrame, path: Path, cfg) -> None:
    """Top view: green success, red failure, yellow mixed over repeats; robot outline; camera FOV."""
    fig, ax = plt.subplots(figsize=(6, 6))
    x0, x1, y0, y1 = (-0.09, 0.22, -0.30, 0.30)
    ax.add_patch(
        plt.Rectangle((y0, x0), y1 - y0, x1 - x0, color="#d9c4a0", alpha=0.5, label="table")
    )
    from naograsp.experiment.config import campaign_region, method_head_pose
    from naograsp.experiment.workspace import camera_footprint

    fp = camera_footprint(cfg.scene.table_height, method_head_pose(cfg))
    ax.fill(fp[:, 1], fp[:, 0], color="#4f8fd6", alpha=0.18, label="bottom camera FOV")
    reg = campaign_region(cfg)
    ax.plot(
        np.r_[reg[:, 1], reg[:1, 1]],
        np.r_[reg[:, 0], reg[:1, 0]],
        "--",
        color="#4f8fd6",
        lw=1,
        label="sampled region",
    )
    # robot outline (top view): torso box, feet, right shoulder
    ax.add_patch(plt.Rectangle((-0.06, -0.21), 0.12, 0.09, fill=False, lw=1.5, ec="k"))
    for fy in (-0.129, 0.129):
        ax.add_patch(plt.Rectangle((fy - 0.04, -0.03), 0.08, 0.12, fill=False, lw=1, ec="k"))
    ax.plot([0], [-0.19], "k^", ms=6)
    df = df.copy()
    df["x"] = df["cube_xy"].map(lambda v: _xy(v)[0]) if "cube_xy" in df else df["cube_xy.0"]
    df["y"] = df["cube_xy"].map(lambda v: _xy(v)[1]) if "cube_xy" in df else df["cube_xy.1"]
    g = df.groupby(["x", "y"])["success"].agg(["mean", "count"]).reset_index()
    colors = np.where(g["mean"] >= 1.0, "#2ca02c", np.where(g["mean"] <= 0.0, "#d62728", "#ffbf00"))
    ax.scatter(g["y"], g["x"], c=colors, s=80, edgecolors="k", linewidths=0.5, zorder=3)
    k, n = int(df["success"].sum()), len(df)
    ax.set_title(f"success map: {k}/{n} ({100 * k / max(n, 1):.0f} %) — paper 000: 37/50 (74 %)")
    ax.set_xlabel("y (m, left)")
    ax.set_ylabel("x (m, forward)")
    ax.invert_xaxis()
    ax.set_aspect("equal")
    ax.set_xlim(0.2, -0.35)
    ax.set_ylim(-0.25, 0.25)
    ax.legend(loc="upper right", fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _xy(v):
    if isinstance(v, str):
        v = [float(t) for t in v.strip("[]() ").split(",")]
    return v


E0_COLUMNS = {"visibility": "visibility_e0", "pregrasp": "pregrasp_e0_m", "grasp": "grasp_e0_m"}


def table2(df: pd.DataFrame, tasks, strategies, mbt_tasks_config: dict) -> pd.DataFrame:
    """Rows task × strategy: n, mean_s, std_s, improvement over exponential, theory, paper.

    The theory column is eq. 6 (switching) or the integral of eq. 7 (adaptive) with Table I's
    e_lim, e_inf and the configured gains, from the initial error e0 measured in the runs
    (median), since a simulated start need not match Table I's e0."""
    from naograsp.experiment.studies import PAPER_TABLE2

    rows = []
    for task in tasks:
        col = f"converge_time_s.{task}"
        e0_col = E0_COLUMNS.get(task)
        e0 = None
        if e0_col in df:
            e0s = pd.to_numeric(df[e0_col], errors="coerce").dropna()
            e0 = float(e0s.median()) if len(e0s) else None
        base = None
        for s in strategies:
            sub = df[(df["gain"] == s)]
            t = (
                pd.to_numeric(sub[col], errors="coerce").dropna()
                if col in sub
                else pd.Series([], dtype=float)
            )
            mean = float(t.mean()) if len(t) else float("nan")
            if s == "exponential":
                base = mean
            imp = 100 * (1 - mean / base) if base and s != "exponential" else None
            theory = _theory(task, s, mbt_tasks_config, e0)
            paper = PAPER_TABLE2.get((task, s), (None, None))
            rows.append(
                dict(
                    task=task,
                    strategy=s,
                    n=int(len(t)),
                    mean_s=round(mean, 3),
                    std_s=round(float(t.std(ddof=1)), 3) if len(t) > 1 else None,
                    improvement_pct=None if imp is None else round(imp, 1),
                    theory_improvement_pct=theory,
                    paper_mean_s=paper[0],
                    paper_improvement_pct=paper[1],
                )
            )
    return pd.DataFrame(rows)


def _theory(task: str, strategy: str, tasks_cfg: dict, e0: float | None = None) -> float | None:
    """eq. 6 for switching; the continuous-time integral of eq. 7 for adaptive."""
    c = tasks_cfg.get(task)
    if not c or strategy == "exponential":
        return None
    from naograsp.control.gains import continuous_convergence_time, gain_from_task_config

    e0 = e0 if e0 is not None else c.get("e0", c.get("e0_m"))
    e_inf = c.get("e_inf", c.get("e_inf_m"))
    if e0 <= e_inf:
        return None
    if strategy == "switching":
        e_lim = c.get("e_lim", c.get("e_lim_m"))
        return round(
            100 * (1 - switching_time_ratio(c["lam0"], c["lam1"], max(e0, e_lim), e_lim, e_inf)), 1
        )
    t_exp = continuous_convergence_time(gain_from_task_config("exponential", c), e0, e_inf)
    t_ad = continuous_convergence_time(gain_from_task_config("adaptive", c), e0, e_inf)
    return round(100 * (1 - t_ad / t_exp), 1)


def write_gain_outputs(df: pd.DataFrame, out: Path, tasks, strategies) -> pd.DataFrame:
    import tomllib

    from naograsp.paths import CONFIGS_DIR

    tasks_cfg = tomllib.loads((CONFIGS_DIR / "mbt.toml").read_text()).get("tasks", {})
    t2 = table2(df, tasks, strategies, tasks_cfg)
    t2.to_csv(out / "table2.csv", index=False)
    (out / "table2.md").write_text(markdown_table(t2) + "\n")
    df.to_csv(out / "runs.csv", index=False)
    return t2


def markdown_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    rows = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        rows.append("| " + " | ".join("" if pd.isna(r[c]) else str(r[c]) for c in cols) + " |")
    return "\n".join(rows)


def plot_error_curves(traces: dict[str, pd.DataFrame], path: Path) -> None:
    """Fig. 5: error components over time, one column per strategy, one row per task."""
    groups = [
        ("visibility", ["vis_ex", "vis_ey"]),
        ("pre-grasp", ["pre_ex", "pre_ey", "pre_ez", "pre_eyaw"]),
        ("grasp", ["grasp_ex", "grasp_ey", "grasp_ez", "grasp_eyaw"]),
    ]
    fig, axes = plt.subplots(3, len(traces), figsize=(4 * len(traces), 7), squeeze=False)
    for j, (name, tr) in enumerate(traces.items()):
        for i, (task, cols) in enumerate(groups):
            ax = axes[i, j]
            for c in cols:
                if c in tr:
                    m = tr[c].notna()
                    ax.plot(tr["t"][m], tr[c][m], label=c.split("_")[1])
            ax.set_title(f"{name}: {task}", fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
        axes[-1, j].set_xlabel("time (s)")
    fig.tight_layout()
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
    a1.set_ylabel("‖e‖ visibility")
    a2.set_ylabel("λ (1/s)")
    a2.set_xlabel("time (s)")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""`naograsp compare-methods`: several grasp methods on the same cubes, with paired statistics.

Same cubes. The cube positions are built once — sampled (or a grid) over the comparison region,
which is ``[campaign] region`` if set, else the sweep region of the virtual-thumb method (the
bottom camera's view with its grasping head pose: paper 000's region, whatever methods are
compared) — with one seed per (position, repeat) from the campaign seed
(``sampling.trial_seeds``). Every method gets one trial per (position, repeat) with that seed:
the positions and seeds of ``sweep-grid --method virtual-thumb`` with the same ``--positions``
and ``--seed``. Every method must be able to see the region's cubes from its start: the
virtual thumb starts from SitReady, whose camera footprint is the region; the mbt's default
``start_head_rad`` looks at the default cube (0, -0.10) only (from it 21 of the 50 cubes of the
reproduction could not be clicked at t = 0), and SitReady's own view is too low for the cubes'
top corners (23 of 50), so the mbt starts with ``COMPARISON_MBT_HEAD``. The mbt's own arm
start (``initial_arm_angles``) and anything a user's config sets are kept.

Paired statistics. Trials are paired by (cube position, repeat); a pair whose seeds differ, or
a trial without a partner, is an error (`ComparisonError`), not a pair. For each pair of
methods, McNemar's exact test (``stats.mcnemar_exact``) on the discordant pairs: A succeeded
where B failed (b) and the reverse (c).

Time to grasp. ``grasp_time_s`` of a trial record: the robot clock (s since the trial started)
when the method began to lift the cube, as the method reports it in ``MethodResult.extra``
(both built-in methods and the example plugin do; a plugin that does not has no times). The
distributions are over successful trials.

Outputs in the campaign directory: ``trials.csv`` (the engine's; a ``method`` column),
``compare.md``, ``compare.json``, ``success_maps.png`` (one panel per method, with the arm's
kinematic reach), ``grasp_time.png``, ``outcomes.png``, ``reach.json``.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.campaign import store
from naograsp.campaign.sampling import grid_positions, sample_positions
from naograsp.campaign.stats import _success_bool, mcnemar_exact, wilson_interval
from naograsp.campaign.store import write_json_atomic
from naograsp.experiment.config import NaograspConfig, campaign_region
from naograsp.experiment.studies import run_study, study_manifest
from naograsp.methods.base import OUTCOMES
from naograsp.methods.registry import slug

ALPHA = 0.05


class ComparisonError(ValueError):
    """Trials that are not the same cubes and seeds for every method, or bad method names."""


# ------------------------------------------------------------------------------------ specs


# Chosen from the geometry of the region, not from trial outcomes: of the head poses on a
# 0.05 rad grid (yaw -0.15..-0.30, pitch 0.15..0.35), the one from which the most cubes on a
# 10 x 12 grid over the region (78 points) show at least 6 of their 8 corners to the camera
# (86 %; at least 4 corners, what PnP needs: 95 %). Ray-cast visibility, GroundTruth.
COMPARISON_MBT_HEAD = (-0.20, 0.25)


def with_method(cfg: NaograspConfig, method: str) -> NaograspConfig:
    """``cfg`` for one method of the comparison: the mbt with ``COMPARISON_MBT_HEAD`` unless the
    user's config sets its start head (module doc)."""
    update: dict = {"trial": cfg.trial.model_copy(update={"method": method})}
    if method == "mbt" and "start_head_rad" not in cfg.mbt.get("servo", {}):
        servo = {**cfg.mbt.get("servo", {}), "start_head_rad": list(COMPARISON_MBT_HEAD)}
        update["mbt"] = {**cfg.mbt, "servo": servo}
    return cfg.model_copy(update=update)


def comparison_region(cfg: NaograspConfig) -> np.ndarray:
    """``[campaign] region``, else the virtual-thumb method's sweep region (paper 000's)."""
    return campaign_region(with_method(cfg, "virtual-thumb"))


def check_methods(methods: tuple[str, ...] | list[str]) -> tuple[str, ...]:
    """At least two distinct methods, each one the registry can find and build."""
    from naograsp.methods.registry import MethodError, resolve

    methods = tuple(methods)
    if len(methods) < 2:
        raise ComparisonError(f"--methods: need at least two methods, got {list(methods)}")
    dup = sorted({m for m in methods if methods.count(m) > 1})
    if dup:
        raise ComparisonError(f"--methods: {dup[0]!r} is listed twice")
    slugs = [slug(m) for m in methods]
    if len(set(slugs)) != len(slugs):
        raise ComparisonError(f"--methods: {methods} give the same trial-id names {slugs}")
    for m in methods:
        try:
            resolve(m)
        except MethodError as e:
            raise ComparisonError(f"--methods: {e}") from None
    return methods


def comparison_positions(
    cfg: NaograspConfig, positions: int | None, grid: tuple[int, int] | None, seed: int
) -> np.ndarray:
    region = comparison_region(cfg)
    if grid:
        xy = grid_positions(grid[0], grid[1], region)
        if len(xy) == 0:
            raise ComparisonError(f"--grid: no point of a {grid[0]} x {grid[1]} grid in the region")
        return xy
    return sample_positions(positions, region, seed)


def comparison_specs(
    cfg: NaograspConfig,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
) -> list[camp.TrialSpec]:
    """One spec per (method, position, repeat); the positions and the per-(position, repeat)
    seeds are built once and are the same for every method."""
    xy = comparison_positions(cfg, positions, grid, seed)
    params = [{"cube_xy": [round(float(x), 5), round(float(y), 5)]} for x, y in xy]
    specs: list[camp.TrialSpec] = []
    for m in methods:
        per = [{**p, "method": m} for p in params]
        cm = with_method(cfg, m)
        # make_specs draws seed i*repeats + r from (seed, len(params)*repeats): identical per method
        specs += camp.make_specs(
            f"cmp-{slug(m)}", cm.model_dump(mode="json"), per, repeats=repeats, seed=seed
        )
    return specs


def compare_methods(
    cfg: NaograspConfig,
    out: Path,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> dict[str, Any]:
    """Run the comparison campaign into `out` (resumable) and write its outputs; the summary."""
    methods = check_methods(methods)
    specs = comparison_specs(cfg, methods, positions, grid, repeats, seed)
    manifest = study_manifest(
        cfg, "compare-methods", methods=list(methods), positions=positions, grid=grid,
        repeats=repeats, seed=seed,
    )  # fmt: skip
    df = run_study(out, specs, manifest, workers, scheduler, resume, quiet, timeout_wall_s=900.0)
    return write_comparison(df, out, cfg, methods)


# ------------------------------------------------------------------------------------ pairing


def _keyed(df: pd.DataFrame) -> pd.DataFrame:
    from naograsp.experiment.figures import cube_positions

    xy = cube_positions(df)
    rep = df["repeat"] if "repeat" in df else pd.Series(0, index=df.index)
    return df.assign(
        _x=np.round(xy[:, 0], 5), _y=np.round(xy[:, 1], 5), _r=rep.astype(int).to_numpy()
    )


def pair_trials(df: pd.DataFrame, methods: tuple[str, ...]) -> pd.DataFrame:
    """One row per (cube position, repeat) with every method's trial: columns x, y, repeat,
    seed, and ``success|outcome|grasp_time_s`` + ``.<method>``. ComparisonError unless every
    method has exactly one trial at every (position, repeat) and the same seed there."""
    k = _keyed(df)
    key = ["_x", "_y", "_r"]
    wide = None
    for m in methods:
        sub = k[k["method"] == m]
        if not len(sub):
            raise ComparisonError(f"no trials of method {m!r}")
        if sub.duplicated(key).any():
            raise ComparisonError(f"method {m!r} has two trials at one (position, repeat)")
        t = sub[key].copy()
        t[f"seed.{m}"] = sub["seed"].astype("int64").to_numpy()
        t[f"success.{m}"] = _success_bool(sub["success"]).to_numpy()
        t[f"outcome.{m}"] = sub["outcome"].fillna("missing").astype(str).to_numpy()
        gt = sub["grasp_time_s"] if "grasp_time_s" in sub else pd.Series(np.nan, index=sub.index)
        t[f"grasp_time_s.{m}"] = pd.to_numeric(gt, errors="coerce").to_numpy()
        if wide is None:
            wide = t
            continue
        merged = wide.merge(t, on=key, how="outer", indicator=True)
        lonely = merged[merged["_merge"] != "both"]
        if len(lonely):
            r = lonely.iloc[0]
            raise ComparisonError(
                f"the methods did not meet the same cubes: {len(lonely)} (position, repeat) "
                f"without a partner, e.g. cube ({r['_x']}, {r['_y']}) repeat {int(r['_r'])}"
            )
        wide = merged.drop(columns="_merge")
    assert wide is not None
    seeds = wide[[f"seed.{m}" for m in methods]].to_numpy()
    bad = (seeds != seeds[:, :1]).any(axis=1)
    if bad.any():
        r = wide[bad].iloc[0]
        raise ComparisonError(
            f"the methods did not get the same seeds: cube ({r['_x']}, {r['_y']}) repeat "
            f"{int(r['_r'])} has seeds {seeds[bad][0].tolist()}"
        )
    wide = wide.rename(columns={"_x": "x", "_y": "y", "_r": "repeat"})
    wide["seed"] = seeds[:, 0]
    wide = wide.drop(columns=[f"seed.{m}" for m in methods])
    return wide.sort_values(["x", "y", "repeat"]).reset_index(drop=True)


def paired_counts(wide: pd.DataFrame, a: str, b: str) -> dict[str, Any]:
    """Pairs where both / only a / only b / neither succeeded, and McNemar's exact p."""
    sa, sb = wide[f"success.{a}"].to_numpy(bool), wide[f"success.{b}"].to_numpy(bool)
    out = dict(
        a=a,
        b=b,
        n=int(len(wide)),
        both=int((sa & sb).sum()),
        a_only=int((sa & ~sb).sum()),
        b_only=int((~sa & sb).sum()),
        neither=int((~sa & ~sb).sum()),
    )
    out["p"] = mcnemar_exact(out["a_only"], out["b_only"])
    ta, tb = wide[f"grasp_time_s.{a}"].to_numpy(float), wide[f"grasp_time_s.{b}"].to_numpy(float)
    both_t = sa & sb & np.isfinite(ta) & np.isfinite(tb)
    out["n_both_timed"] = int(both_t.sum())
    out["median_time_diff_s"] = float(np.median(ta[both_t] - tb[both_t])) if both_t.any() else None
    out["a_faster"] = int((ta[both_t] < tb[both_t]).sum())
    return out


def _time_stats(t: np.ndarray) -> dict[str, Any]:
    t = t[np.isfinite(t)]
    if not len(t):
        return dict(n=0, median=None, q25=None, q75=None, mean=None, min=None, max=None)
    q25, med, q75 = (float(v) for v in np.percentile(t, [25, 50, 75]))
    return dict(
        n=int(len(t)), median=med, q25=q25, q75=q75, mean=float(t.mean()), min=float(t.min()),
        max=float(t.max()),
    )  # fmt: skip


def comparison(df: pd.DataFrame, methods: tuple[str, ...]) -> dict[str, Any]:
    """Every number of the comparison, from the trials table alone."""
    wide = pair_trials(df, methods)
    per: dict[str, Any] = {}
    for m in methods:
        ok = wide[f"success.{m}"].to_numpy(bool)
        k, n = int(ok.sum()), int(len(ok))
        lo, hi = wilson_interval(k, n)
        oc = wide[f"outcome.{m}"].value_counts()
        t = wide[f"grasp_time_s.{m}"].to_numpy(float)
        per[m] = dict(
            n=n,
            k=k,
            success_rate=k / n if n else None,
            ci_low=lo,
            ci_high=hi,
            outcome_counts={o: int(oc[o]) for o in _outcome_order(oc.index)},
            grasp_time_s=_time_stats(t[ok]),
            grasp_time_reported=int(np.isfinite(t).sum()),
        )
    pairs = [paired_counts(wide, a, b) for a, b in itertools.combinations(methods, 2)]
    return dict(
        methods=list(methods),
        n_pairs=int(len(wide)),
        n_positions=int(len(wide[["x", "y"]].drop_duplicates())),
        repeats=int(wide["repeat"].max() + 1) if len(wide) else 0,
        per_method=per,
        pairs=pairs,
        alpha=ALPHA,
    )


def _outcome_order(outcomes) -> list[str]:
    order = list(OUTCOMES)
    return sorted(set(outcomes), key=lambda o: (order.index(o) if o in order else len(order), o))


# ------------------------------------------------------------------------------------ outputs


def write_comparison(
    df: pd.DataFrame,
    out: Path,
    cfg: NaograspConfig,
    methods: tuple[str, ...],
    reach=None,
    trials_note: str | None = None,
) -> dict[str, Any]:
    """compare.json, compare.md and the figures, from the trials table `df`. `reach`: the
    (xs, ys, mask) of the boundary to draw (None: computed once, the virtual-thumb method's
    level-hand reach, and kept in reach.json)."""
    from naograsp.experiment.studies import load_reach, reach_record, sweep_reach

    out = Path(out)
    res = comparison(df, methods)
    region = comparison_region(cfg)
    if reach is None:
        reach = load_reach(out)
    if reach is None:
        r = sweep_reach(with_method(cfg, "virtual-thumb"), region)
        write_json_atomic(out / "reach.json", reach_record(r, region))
        reach = r.as_tuple()
    plot_success_maps(df, methods, out / "success_maps.png", cfg, reach, res)
    plot_grasp_times(res, df, methods, out / "grasp_time.png")
    plot_outcomes(res, out / "outcomes.png")
    res["realism"] = cfg.trial.realism
    res["perception"] = cfg.trial.perception
    res["gain"] = cfg.trial.gain
    write_json_atomic(out / "compare.json", res)
    (out / "compare.md").write_text(
        "\n".join(["# naograsp method comparison", "", *compare_lines(res, "", trials_note)]) + "\n"
    )
    return res


def _fmt_p(p: float) -> str:
    return f"{p:.1e}" if p < 1e-3 else f"{p:.3f}"


def _pct(k: int, n: int) -> str:
    return f"{k}/{n} = {100 * k / n:.0f} %" if n else f"{k}/{n}"


def _time_cell(t: dict[str, Any]) -> str:
    if not t["n"]:
        return "–"
    return f"{t['median']:.1f} s [{t['q25']:.1f}–{t['q75']:.1f}] (n = {t['n']})"


def pair_sentence(p: dict[str, Any], alpha: float = ALPHA) -> str:
    a, b = f"`{p['a']}`", f"`{p['b']}`"
    head = (
        f"{a} vs {b} on the same {p['n']} cubes: both grasped {p['both']}, only {a} "
        f"{p['a_only']}, only {b} {p['b_only']}, neither {p['neither']}; McNemar's exact test "
        f"(two-sided, on the {p['a_only'] + p['b_only']} discordant pairs): p = {_fmt_p(p['p'])}. "
    )
    if p["a_only"] + p["b_only"] == 0:
        verdict = "The two methods succeeded and failed on exactly the same cubes."
    elif p["p"] < alpha:
        more, fewer = (a, b) if p["a_only"] > p["b_only"] else (b, a)
        verdict = (
            f"At the {100 * alpha:.0f} % level, {more} grasps more of these cubes than {fewer}."
        )
    else:
        verdict = (
            f"At the {100 * alpha:.0f} % level the difference is not significant (equal success "
            "probabilities on these cubes are not rejected)."
        )
    tail = ""
    if p["n_both_timed"]:
        d, n, k = p["median_time_diff_s"], p["n_both_timed"], p["a_faster"]
        if d == 0:
            tail = (
                f" On the {n} cubes both grasped, the median paired difference of the time to "
                f"grasp is 0 s ({a} was faster on {k} of them)."
            )
        else:
            tail = (
                f" On the {n} cubes both grasped, {a} began the lift {abs(d):.1f} s "
                f"{'earlier' if d < 0 else 'later'} than {b} (median of the paired differences; "
                f"{a} was faster on {k} of them)."
            )
    return head + verdict + tail


def compare_lines(res: dict[str, Any], prefix: str = "", trials_note: str | None = None) -> list:
    """The comparison as markdown (compare.md, and the reproduce report's section); `prefix` is
    the path from the document to the comparison directory."""
    methods = res["methods"]
    per = res["per_method"]
    n_pairs, n_pos = res["n_pairs"], res["n_positions"]
    lines = [
        f"Methods: {', '.join(f'`{m}`' for m in methods)} — each on the same {n_pos} cube "
        f"positions × {res['repeats']} repeat(s) = {n_pairs} trials per method, with the same "
        f"seed at each (position, repeat) for every method (checked from the trial records); "
        f"realism `{res.get('realism', '?')}`, perception `{res.get('perception', '?')}`"
        + (f", mbt gain law `{res['gain']}`" if "mbt" in methods and res.get("gain") else "")
        + ".",
        "",
    ]
    if trials_note:
        lines += [trials_note, ""]
    outcomes = _outcome_order(o for m in methods for o in per[m]["outcome_counts"])
    lines += [
        "| method | successful grasps (95 % CI, Wilson) | time to grasp: median [IQR], successes | "
        + " | ".join(f"`{o}`" for o in outcomes)
        + " |",
        "|---|---|---|" + "---|" * len(outcomes),
    ]
    for m in methods:
        s = per[m]
        cells = " | ".join(str(s["outcome_counts"].get(o, 0)) for o in outcomes)
        lines.append(
            f"| `{m}` | {_pct(s['k'], s['n'])} ({100 * s['ci_low']:.0f}–{100 * s['ci_high']:.0f} %)"
            f" | {_time_cell(s['grasp_time_s'])} | {cells} |"
        )
    no_time = [m for m in methods if per[m]["k"] and not per[m]["grasp_time_s"]["n"]]
    lines += [
        "",
        "Time to grasp: the robot clock from the trial's start to the start of the lift "
        "(`grasp_time_s`, as each method reports it), over the successful trials."
        + (
            f" {', '.join(f'`{m}`' for m in no_time)} report(s) no `grasp_time_s`."
            if no_time
            else ""
        ),
        "",
        f"![success maps]({prefix}success_maps.png)",
        "",
        "#### Paired comparison (McNemar's exact test)",
        "",
        "| A | B | pairs | both | only A | only B | neither | p |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for p in res["pairs"]:
        lines.append(
            f"| `{p['a']}` | `{p['b']}` | {p['n']} | {p['both']} | {p['a_only']} | "
            f"{p['b_only']} | {p['neither']} | {_fmt_p(p['p'])} |"
        )
    lines.append("")
    lines += [f"- {pair_sentence(p, res['alpha'])}" for p in res["pairs"]]
    if len(res["pairs"]) > 1:
        lines.append(
            f"- {len(res['pairs'])} pairs, each tested on its own at the 5 % level (p-values not "
            f"adjusted; Bonferroni's level for all of them together: "
            f"{res['alpha'] / len(res['pairs']):.4f})."
        )
    lines += [
        "",
        f"![time to grasp]({prefix}grasp_time.png)",
        "",
        f"![outcomes]({prefix}outcomes.png)",
        "",
    ]
    return lines


# ------------------------------------------------------------------------------------ figures


def plot_success_maps(df, methods, path: Path, cfg: NaograspConfig, reach, res) -> None:
    """One success-map panel per method, the same cubes on each, the arm's reach boundary."""
    import matplotlib.pyplot as plt

    from naograsp.experiment.config import method_head_pose
    from naograsp.experiment.figures import draw_success_map
    from naograsp.experiment.workspace import camera_footprint, shoulder_xy

    vt = with_method(cfg, "virtual-thumb")
    footprint = camera_footprint(cfg.scene.table_height, method_head_pose(vt))
    region, shoulder = comparison_region(cfg), shoulder_xy()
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
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_grasp_times(res, df, methods, path: Path) -> None:
    """Time to grasp of the successful trials per method: box and points."""
    import matplotlib.pyplot as plt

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
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_outcomes(res, path: Path) -> None:
    """Outcome counts per method (stacked bars)."""
    import matplotlib.pyplot as plt

    from naograsp.experiment.figures import OUTCOME_STYLE

    methods = res["methods"]
    per = res["per_method"]
    outcomes = _outcome_order(o for m in methods for o in per[m]["outcome_counts"])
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
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# ------------------------------------------------------------------------------------ reproduce

REPRODUCE_DIR = "compare"  # under a reproduction: the mbt trials of the comparison
REPRODUCE_METHODS = ("virtual-thumb", "mbt")


def reproduce_specs(cfg: NaograspConfig, positions: int, seed: int = 0) -> list[camp.TrialSpec]:
    """The mbt trials of the reproduction's comparison (see `reproduce_comparison`)."""
    return comparison_specs(cfg, ("mbt",), positions, None, 1, seed)


def reproduce_comparison(
    cfg: NaograspConfig,
    out: Path,
    positions: int,
    seed: int = 0,
    workers: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    quiet: bool = False,
) -> pd.DataFrame:
    """`naograsp reproduce`'s comparison on paper 000's region under `paper` realism: the
    virtual-thumb trials are those of the reproduction's `sweep` campaign (same positions, seeds
    and config as the comparison would give them, so rerunning them would only repeat them); this
    runs the mbt trials at those cubes into ``out/compare``. `cfg`: the `paper`-realism config."""
    specs = reproduce_specs(cfg, positions, seed)
    manifest = study_manifest(
        cfg,
        "compare-methods (reproduce: mbt trials; virtual-thumb trials in ../sweep)",
        methods=list(REPRODUCE_METHODS),
        positions=positions,
        seed=seed,
    )
    return run_study(
        out / REPRODUCE_DIR,
        specs,
        manifest,
        workers,
        scheduler,
        resume,
        quiet,
        timeout_wall_s=900.0,
    )


def comparison_section(
    out: Path, tables: dict[str, pd.DataFrame | None] | None = None, number: int = 4
) -> list[str]:
    """The reproduce report's method comparison, rebuilt from the ``out/sweep`` (virtual-thumb)
    and ``out/compare`` (mbt) trials (`tables`: those campaigns' tables if already read); [] without
    them. Writes the comparison outputs to ``out/compare``."""
    import json

    out = Path(out)
    d = out / REPRODUCE_DIR
    tables = tables or {}
    vt, mbt = tables.get("sweep"), tables.get(REPRODUCE_DIR)
    if vt is None and (out / "sweep" / "trials.csv").exists():
        vt = store.read_trials_csv(out / "sweep")
    if mbt is None and (d / "trials.csv").exists():
        mbt = store.read_trials_csv(d)
    if vt is None or mbt is None or not (d / "manifest.json").exists():
        return []
    if "method" not in vt:
        vt = vt.assign(method="virtual-thumb")
    df = pd.concat([vt, mbt], ignore_index=True)
    manifest = json.loads((d / "manifest.json").read_text())
    cfg = NaograspConfig.model_validate(manifest["config"])
    realism = cfg.trial.realism
    head = [f"## {number}. Method comparison on paper 000's region (`{realism}` realism)", ""]
    note = (
        f"The `virtual-thumb` trials are those of the `{realism}`-realism sweep above "
        "(`sweep/trials.csv`); the `mbt` trials were run at the same cubes with the same seeds "
        f"(`{REPRODUCE_DIR}/trials.csv`). The virtual thumb starts from SitReady, whose camera "
        "footprint is this region; the mbt with its head at (yaw, pitch) = "
        f"{COMPARISON_MBT_HEAD} rad, from which most of the region's cubes show their corners "
        "(`compare_methods.COMPARISON_MBT_HEAD`)."
    )
    sweep_manifest = out / "sweep" / "manifest.json"
    if sweep_manifest.exists():
        diff = config_differences(
            json.loads(sweep_manifest.read_text()).get("config", {}), manifest["config"]
        )
        note += (
            " Both campaigns ran with the same configuration but for the method."
            if not diff
            else f" Their configurations differ in {', '.join(diff)}: not the same conditions."
        )
    try:
        from naograsp.experiment.studies import load_reach

        reach = load_reach(out / "sweep")  # the virtual-thumb sweep's: the same reach grid
        res = write_comparison(df, d, cfg, REPRODUCE_METHODS, reach, trials_note=note)
    except ComparisonError as e:
        return [*head, f"No paired comparison: {e}.", ""]
    return [*head, *compare_lines(res, f"{REPRODUCE_DIR}/", note)]


def config_differences(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """Dotted keys where two campaign configs differ, `trial.method` left out."""
    from naograsp.campaign import flatten

    fa, fb = flatten(a), flatten(b)
    keys = (set(fa) | set(fb)) - {"trial.method"}
    return sorted(k for k in keys if fa.get(k) != fb.get(k))

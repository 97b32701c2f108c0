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
top corners (23 of 50), so the mbt starts with its ``COMPARISON_HEAD`` (each method's
``comparison_section`` hook, naograsp.methods.registry). The mbt's own arm start
(``initial_arm_angles``) and anything a user's config sets are kept.

Paired statistics. Trials are paired by (cube position, repeat); a pair whose seeds differ, or
a trial without a partner, is an error (`ComparisonError`), not a pair. For each pair of
methods, McNemar's exact test (``stats.mcnemar_exact``) on the discordant pairs: A succeeded
where B failed (b) and the reverse (c).

Time to grasp. ``grasp_time_s`` of a trial record: the robot clock (s since the trial started)
when the method began to lift the cube, as the method reports it in ``MethodResult.extra``
distributions are over successful trials.

This module is the study: its trials, its campaign and its numbers (``comparison``, the content of
``compare.json``). Its outputs in the campaign directory — ``compare.md``, ``compare.json``,
``success_maps.png`` (one panel per method, with the arm's kinematic reach), ``grasp_time.png``,
``outcomes.png``, ``reach.json`` — are written by ``naograsp.reports.comparison``.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.campaign.sampling import sample_positions
from naograsp.campaign.stats import ALPHA, mcnemar_exact, success_bool, wilson_interval
from naograsp.experiment.config import (
    NaograspConfig,
    load_config,
    method_section,
    with_method_section,
    with_trial,
)
from naograsp.experiment.records import cube_positions, outcome_order
from naograsp.experiment.studies import (
    MBT_TIMEOUT_WALL_S,
    grid_in_region,
    run_study,
    study_manifest,
)
from naograsp.experiment.workspace import SweepGeometry, sweep_geometry
from naograsp.methods.registry import DEFAULT_METHOD, comparison_section, slug


class ComparisonError(ValueError):
    """Trials that are not the same cubes and seeds for every method, or bad method names."""


# ------------------------------------------------------------------------------------ specs


def with_method(cfg: NaograspConfig, method: str) -> NaograspConfig:
    """``cfg`` for one method of the comparison: its section as the method adapts it to the
    comparison's region (``registry.comparison_section``: the mbt's start head unless the
    user's config sets it; module doc)."""
    cfg = with_trial(cfg, method=method)
    section = method_section(cfg, method)
    adapted = comparison_section(method, section)
    return cfg if adapted == section else with_method_section(cfg, method, adapted)


def comparison_geometry(cfg: NaograspConfig) -> SweepGeometry:
    """The comparison's footprint and region: those of the default method's sweep (the virtual
    thumb's view with ``[campaign] region`` if set, else paper 000's region), whatever methods
    are compared."""
    return sweep_geometry(with_method(cfg, DEFAULT_METHOD))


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


def check_method_configs(
    config: Path | None,
    methods: tuple[str, ...],
    overrides: dict[str, dict[str, Any]],
    option_names: dict[str, str],
) -> None:
    """Each method's name and config section validated by the method's own model: ``config``
    loaded with ``overrides`` and the method as ``[trial] method`` (ConfigError, naming
    ``--methods`` for a bad method)."""
    names = {**option_names, "trial.method": "--methods"}
    for m in methods:
        over = {**overrides, "trial": {**overrides.get("trial", {}), "method": m}}
        load_config(config, over, option_names=names, methods=methods)


def comparison_positions(
    region: np.ndarray, positions: int | None, grid: tuple[int, int] | None, seed: int
) -> np.ndarray:
    """The cube positions, built once for every method: sampled (or a grid) over ``region``."""
    if grid:
        return grid_in_region(grid, region)  # ConfigError if empty, a note if clipped
    return sample_positions(positions, region, seed)


def comparison_specs(
    cfg: NaograspConfig,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    seed: int = 0,
    region: np.ndarray | None = None,
) -> list[camp.TrialSpec]:
    """One spec per (method, position, repeat); the positions (over ``region``, else the
    comparison's) and the per-(position, repeat) seeds are built once and are the same for every
    method."""
    region = comparison_geometry(cfg).region if region is None else region
    xy = comparison_positions(region, positions, grid, seed)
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


def run_comparison(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    methods: tuple[str, ...],
    positions: int | None = 50,
    grid: tuple[int, int] | None = None,
    repeats: int = 1,
    region: np.ndarray | None = None,
) -> pd.DataFrame:
    """Run the comparison campaign into ``opts.out`` (resumable); its trials table."""
    seed = opts.seed
    methods = check_methods(methods)
    specs = comparison_specs(cfg, methods, positions, grid, repeats, seed, region)
    manifest = study_manifest(
        cfg, "compare-methods", methods=list(methods), positions=positions, grid=grid,
        repeats=repeats, seed=seed,
    )  # fmt: skip
    return run_study(opts, specs, manifest, MBT_TIMEOUT_WALL_S)


# ------------------------------------------------------------------------------------ pairing


def _keyed(df: pd.DataFrame) -> pd.DataFrame:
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
        t[f"success.{m}"] = success_bool(sub["success"]).to_numpy()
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
            outcome_counts={o: int(oc[o]) for o in outcome_order(oc.index)},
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


# ------------------------------------------------------------------------------------ reproduce

REPRODUCE_DIR = "compare"  # under a reproduction: the mbt trials of the comparison
REPRODUCE_METHODS = ("virtual-thumb", "mbt")


def reproduce_specs(cfg: NaograspConfig, positions: int, seed: int = 0) -> list[camp.TrialSpec]:
    """The mbt trials of the reproduction's comparison (see `reproduce_comparison`)."""
    return comparison_specs(cfg, ("mbt",), positions, None, 1, seed)


def reproduce_comparison(
    cfg: NaograspConfig, opts: camp.RunOptions, positions: int
) -> pd.DataFrame:
    """`naograsp reproduce`'s comparison on paper 000's region under `paper` realism: the
    virtual-thumb trials are those of the reproduction's `sweep` campaign (same positions, seeds
    and config as the comparison would give them, so rerunning them would only repeat them); this
    runs the mbt trials at those cubes into ``opts.out/compare``. `cfg`: the `paper`-realism
    config."""
    seed = opts.seed
    specs = reproduce_specs(cfg, positions, seed)
    manifest = study_manifest(
        cfg,
        "compare-methods (reproduce: mbt trials; virtual-thumb trials in ../sweep)",
        methods=list(REPRODUCE_METHODS),
        positions=positions,
        seed=seed,
    )
    return run_study(opts.under(REPRODUCE_DIR), specs, manifest, MBT_TIMEOUT_WALL_S)

"""Which of the robot's errors cost grasps (`naograsp sensitivity`, issue 18 item 5).

The virtual thumb's sweep over paper 000's region, run once per effect of the `paper` realism
profile alone (``get_profile("paper:<effect>")``: the other effects' fields zeroed, the kept
effect drawing what it draws under the full profile, its stream keyed by its name), once with
all of them (``paper``) and once on the ideal robot, the reference. Every sub-campaign has the
cubes and trial seeds of ``sweep-grid --realism ideal --positions N --seed S``: the positions
are sampled once, over the region of that sweep (``sweep_geometry`` of the ideal config; the
camera's view does not depend on the realism), and ``sweep_specs`` draws trial seed ``i`` from
``(seed, i)`` whatever the config; `pair_with_reference` refuses tables where they differ.

Each sub-campaign is a campaign of its own (resumable) in ``DIR/<effect>/``; a caller that
already has the ideal or the `paper` sweep at the same cubes and seeds (``naograsp reproduce``)
passes it as ``reuse`` instead of running it again. ``DIR/sensitivity.json`` says where each
effect's trials are.

Numbers, from the per-trial records alone (`sensitivity_table`, `cause_table`): per effect the
successes of ``n`` trials, the rate with Wilson's 95 % interval (``campaign.stats``), and
McNemar's exact two-sided test against the ideal robot on the paired trials (same cube and
seed): ``b`` pairs where the ideal robot grasped and the effect's did not, ``c`` the reverse,
``p = mcnemar_exact(b, c)``; the reference's own row has no p (empty). The failure causes of
``naograsp.experiment.causes`` are counted per effect.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from naograsp import campaign as camp
from naograsp.campaign import store
from naograsp.campaign.stats import mcnemar_exact, success_bool, wilson_interval
from naograsp.experiment import studies
from naograsp.experiment.causes import CAUSES
from naograsp.experiment.config import NaograspConfig, with_trial
from naograsp.experiment.records import cube_positions, failure_causes
from naograsp.experiment.studies import SWEEP_TIMEOUT_WALL_S, study_manifest, sweep_specs
from naograsp.experiment.workspace import sweep_geometry
from naograsp.robot.realism import EFFECT_NAMES

SENSITIVITY_DIR = "sensitivity"  # under a reproduction
REFERENCE = "ideal"
ALL_EFFECTS = "paper"
EFFECTS = (REFERENCE, *EFFECT_NAMES, ALL_EFFECTS)  # the rows, in this order
SOURCES_JSON = "sensitivity.json"
CSV = "sensitivity.csv"
CAUSES_CSV = "sensitivity_causes.csv"
COLUMNS = ("effect", "n", "successes", "rate", "ci_low", "ci_high", "mcnemar_p_vs_ideal")


class SensitivityError(ValueError):
    """Sub-campaigns that are not the same cubes and seeds, or missing trials."""


def effect_realism(effect: str) -> str:
    """The realism of one row: ``ideal``, ``paper`` or ``paper:<effect>``."""
    if effect in (REFERENCE, ALL_EFFECTS):
        return effect
    if effect not in EFFECT_NAMES:
        raise SensitivityError(f"unknown effect {effect!r}; choose among {', '.join(EFFECTS)}")
    return f"{ALL_EFFECTS}:{effect}"


def sensitivity_configs(cfg: NaograspConfig) -> dict[str, NaograspConfig]:
    """The virtual-thumb config of each row (`EFFECTS`), the rest of `cfg` unchanged."""
    return {e: with_trial(cfg, method="virtual-thumb", realism=effect_realism(e)) for e in EFFECTS}


def sensitivity_specs(
    cfg: NaograspConfig, positions: int, seed: int = 0, region: np.ndarray | None = None
) -> dict[str, list[camp.TrialSpec]]:
    """Each row's trials: ``sweep_specs`` at the same positions (sampled once over `region`, else
    the ideal sweep's region) and seeds."""
    configs = sensitivity_configs(cfg)
    if region is None:
        region = sweep_geometry(configs[REFERENCE]).region
    return {e: sweep_specs(c, positions, seed=seed, region=region) for e, c in configs.items()}


def sub_dirs(out: Path, reuse: Mapping[str, Path] | None = None) -> dict[str, Path]:
    """Where each row's trials are: ``out/<effect>``, or the directory `reuse` gives."""
    reuse = reuse or {}
    return {e: Path(reuse.get(e, Path(out) / e)) for e in EFFECTS}


def check_sensitivity(
    cfg: NaograspConfig,
    out: Path,
    positions: int,
    resume: bool,
    seed: int = 0,
    reuse: Mapping[str, Path] | None = None,
    region: np.ndarray | None = None,
) -> None:
    """Refuse, before the first trial, sub-campaign directories that hold other trials
    (CampaignError), the checks ``run_campaign`` makes at each start; a reused directory must
    hold these very trials (it is read, never run into)."""
    specs = sensitivity_specs(cfg, positions, seed, region)
    for e, d in sub_dirs(out, reuse).items():
        if reuse and e in reuse:
            continue  # checked when read (`run_sensitivity`): it is run by its own campaign
        if d.is_dir():
            camp.check_existing(d, specs[e], resume)


def run_sensitivity(
    cfg: NaograspConfig,
    opts: camp.RunOptions,
    positions: int = 50,
    reuse: Mapping[str, Path] | None = None,
    region: np.ndarray | None = None,
    trial_fn: str | None = None,
) -> dict[str, pd.DataFrame]:
    """Every row's campaign into ``opts.out/<effect>`` (resumable; one after another on the open
    worker pool, if any), then ``opts.out/sensitivity.json``; each row's trials table. A row in
    `reuse` is read from that directory, which must hold exactly its trials (SensitivityError).
    `trial_fn`: the engine's trial function (None: the studies' ``TRIAL_FN``; tests pass a
    fast stand-in)."""
    out, seed = opts.out, opts.seed
    out.mkdir(parents=True, exist_ok=True)
    specs = sensitivity_specs(cfg, positions, seed, region)
    configs = sensitivity_configs(cfg)
    dirs = sub_dirs(out, reuse)
    _write_sources(out, dirs, positions, seed)
    reused = {e: _read_reused(dirs[e], specs[e]) for e in EFFECTS if reuse and e in reuse}
    tables: dict[str, pd.DataFrame] = {}
    for e in EFFECTS:
        if e in reused:  # read first, above: a mismatch is refused before any row runs
            tables[e] = reused[e]
            continue
        manifest = study_manifest(
            configs[e], "sensitivity", effect=e, positions=positions, seed=seed
        )
        tables[e] = dataclasses.replace(opts, out=dirs[e]).run(
            specs[e],
            trial_fn or studies.TRIAL_FN,
            manifest=manifest,
            timeout_wall_s=SWEEP_TIMEOUT_WALL_S,
            label=f"sensitivity {e}",
        )
    return tables


def _read_reused(directory: Path, specs: list[camp.TrialSpec]) -> pd.DataFrame:
    done = camp.check_existing(directory, specs, resume=True)
    missing = sorted({s.trial_id for s in specs} - set(done))
    if missing:
        raise SensitivityError(
            f"{directory}: {len(missing)} of the sensitivity study's trials are missing "
            f"(e.g. {missing[0]}); run that campaign first"
        )
    if {str(r.get("config_hash")) for r in done.values()} != {s.config_hash for s in specs}:
        raise SensitivityError(f"{directory}: its trials have another configuration")
    return store.write_trials_csv(directory)


def _write_sources(out: Path, dirs: Mapping[str, Path], positions: int, seed: int) -> None:
    def rel(p: Path) -> str:  # relative: the directory can be moved with its neighbours
        return Path(os.path.relpath(p.resolve(), out.resolve())).as_posix()

    store.write_json_atomic(
        out / SOURCES_JSON,
        {
            "positions": positions,
            "seed": seed,
            "effects": {e: rel(d) for e, d in dirs.items()},
            "realism": {e: effect_realism(e) for e in dirs},
        },
    )


def load_sensitivity(out: Path) -> dict[str, pd.DataFrame] | None:
    """Each row's trials table, rebuilt from its per-trial records (the directories
    ``sensitivity.json`` names, else ``out/<effect>``); None without the reference or any other
    row. Rows without trials are left out."""
    out = Path(out)
    dirs = sub_dirs(out)
    try:
        src = json.loads((out / SOURCES_JSON).read_text())
        dirs.update({e: out / p for e, p in src.get("effects", {}).items() if e in EFFECTS})
    except (FileNotFoundError, json.JSONDecodeError):
        pass
    tables = {}
    for e, d in dirs.items():
        if any(store.iter_trial_files(d)):
            tables[e] = store.write_trials_csv(d)
    if REFERENCE not in tables or len(tables) < 2:
        return None
    return tables


# ------------------------------------------------------------------------------------ numbers


def _key(df: pd.DataFrame) -> pd.DataFrame:
    xy = cube_positions(df)
    return pd.DataFrame(
        {
            "trial_id": df["trial_id"].astype(str).to_numpy(),
            "x": np.round(xy[:, 0], 5),
            "y": np.round(xy[:, 1], 5),
            "seed": df["seed"].astype("int64").to_numpy(),
            "success": success_bool(df["success"]).to_numpy(),
        }
    )


def pair_with_reference(tables: Mapping[str, pd.DataFrame], effect: str) -> pd.DataFrame:
    """The row's trials beside the reference's, by trial id: columns trial_id, x, y, seed,
    ``ok_ref``, ``ok``. SensitivityError unless both have the same trials with the same cube
    and seed."""
    ref, sub = _key(tables[REFERENCE]), _key(tables[effect])
    m = ref.merge(sub, on="trial_id", how="outer", suffixes=("_ref", ""), indicator=True)
    lonely = m[m["_merge"] != "both"]
    if len(lonely):
        raise SensitivityError(
            f"{effect}: {len(lonely)} trials without a partner in {REFERENCE} "
            f"(e.g. {lonely['trial_id'].iloc[0]}): not the same sweep"
        )
    for col in ("x", "y", "seed"):
        bad = m[m[col] != m[f"{col}_ref"]]
        if len(bad):
            raise SensitivityError(
                f"{effect}: trial {bad['trial_id'].iloc[0]} has another {col} than in "
                f"{REFERENCE}: not the same cubes and seeds"
            )
    out = m[["trial_id", "x", "y", "seed", "success_ref", "success"]]
    return out.rename(columns={"success_ref": "ok_ref", "success": "ok"}).reset_index(drop=True)


def effect_row(tables: Mapping[str, pd.DataFrame], effect: str) -> dict[str, Any]:
    """One row of ``sensitivity.csv`` plus the discordant pairs (``ideal_only``: the ideal
    robot grasped, this one did not; ``effect_only``: the reverse)."""
    ok = success_bool(tables[effect]["success"]).to_numpy()
    n, k = int(len(ok)), int(ok.sum())
    lo, hi = wilson_interval(k, n)
    row: dict[str, Any] = dict(
        effect=effect, n=n, successes=k, rate=k / n if n else float("nan"), ci_low=lo, ci_high=hi
    )
    if effect == REFERENCE:
        row.update(mcnemar_p_vs_ideal=float("nan"), ideal_only=0, effect_only=0)
    else:
        p = pair_with_reference(tables, effect)
        b = int((p["ok_ref"] & ~p["ok"]).sum())
        c = int((~p["ok_ref"] & p["ok"]).sum())
        row.update(mcnemar_p_vs_ideal=mcnemar_exact(b, c), ideal_only=b, effect_only=c)
    return row


def sensitivity_rows(tables: Mapping[str, pd.DataFrame]) -> list[dict[str, Any]]:
    """`effect_row` of every row present, in `EFFECTS` order."""
    return [effect_row(tables, e) for e in EFFECTS if e in tables]


def sensitivity_table(tables: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """``sensitivity.csv``'s table: exactly `COLUMNS`, one row per effect present."""
    return pd.DataFrame(sensitivity_rows(tables), columns=[*COLUMNS])


def cause_table(tables: Mapping[str, pd.DataFrame]) -> pd.DataFrame:
    """``sensitivity_causes.csv``'s table (effect, cause, count): every cause of
    ``causes.CAUSES`` for every effect present, zero counts included."""
    rows = []
    for e in EFFECTS:
        if e not in tables:
            continue
        vc = failure_causes(tables[e]).dropna().value_counts()
        known = [*CAUSES, *sorted(set(vc.index) - set(CAUSES))]
        rows += [dict(effect=e, cause=c, count=int(vc.get(c, 0))) for c in known]
    return pd.DataFrame(rows, columns=["effect", "cause", "count"])


def write_sensitivity_csvs(
    out: Path, tables: Mapping[str, pd.DataFrame]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``out/sensitivity.csv`` and ``out/sensitivity_causes.csv``; both tables."""
    table, causes = sensitivity_table(tables), cause_table(tables)
    table.to_csv(Path(out) / CSV, index=False)
    causes.to_csv(Path(out) / CAUSES_CSV, index=False)
    return table, causes

"""The reproduction's report (`naograsp reproduce`, `naograsp report DIR`): every table, figure
and sentence of ``report.md`` and of ``README_results.md`` rebuilt from the campaign data under
``DIR`` alone, with the papers' numbers beside ours.

Every sentence is built from the campaign data: a claim about the data (compatible, clustered,
faster, like for like) is made only when its stated rule holds, and the text says so when our
numbers disagree with a paper. Sections: 1. the table plane (here), 2. the sweeps (``sweeps``),
3. Table II (``gains_section``), 4. the method comparison (``comparison``), 5. which of the
robot's errors cost grasps (``sensitivity``), 6. the tuned gains (``tune_section``); the failure
causes of each campaign (``causes``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from naograsp.experiment.compare_methods import REPRODUCE_DIR
from naograsp.experiment.config import NaograspConfig
from naograsp.experiment.reproduction import CAMPAIGNS
from naograsp.experiment.sensitivity import SENSITIVITY_DIR
from naograsp.experiment.studies import STRATEGIES, TASKS
from naograsp.experiment.workspace import shoulder_xy
from naograsp.paper_reference import PAPER000_TABLE_NORMAL_DEG, paper000_table_normal_text
from naograsp.reports.causes import cause_rule_lines
from naograsp.reports.comparison import comparison_section, pair_sentence, write_comparison
from naograsp.reports.files import write_text
from naograsp.reports.gains_section import gains_section
from naograsp.reports.sensitivity import sensitivity_section
from naograsp.reports.sources import ReportError, campaign_table, read_csv, read_json
from naograsp.reports.sweeps import (
    SWEEPS,
    rebuild_sweep,
    snippet_sweeps,
    sweep_section,
    why_rates_differ,
)
from naograsp.reports.table2 import write_gain_outputs
from naograsp.reports.tune_section import tune_section

README_RESULTS = "README_results.md"

__all__ = ["README_RESULTS", "ReportError", "build_report", "is_campaign", "rebuild_campaign"]

# The campaign commands whose directory `naograsp report DIR` rebuilds on its own (manifest.json's
# "study"), and the file that holds each one's result.
CAMPAIGN_OUTPUTS = {
    "sweep-grid": "success_map.png",
    "compare-gains": "table2.md",
    "compare-methods": "compare.md",
}


def build_report(out: Path, missing: Sequence[str] = ()) -> Path:
    """Rebuild figures and tables from the per-trial records under `out` (and the table-plane
    CSV), then write report.md (and README_results.md, the README's results section). ReportError
    if `out` holds no campaign. ``missing``: trials whose damaged records were left out (said at
    the top of report.md)."""
    tables = {name: campaign_table(out / name) for name in CAMPAIGNS}
    tp = out / "table_plane.csv"
    if (
        all(t is None for t in tables.values())
        and not tp.exists()
        and not (out / SENSITIVITY_DIR).is_dir()
    ):
        raise ReportError(
            f"{out} holds no campaign (no trials under {', '.join(c + '/' for c in CAMPAIGNS)} "
            f"or {SENSITIVITY_DIR}/ and no table_plane.csv); point it at a `naograsp reproduce "
            "--out` directory"
        )
    manifest = read_json(out / "sweep" / "manifest.json")
    prefix = _link_prefix(out)
    lines, snippet = _heads(manifest, prefix)
    if missing:
        lines += [
            f"**Built without {len(missing)} damaged trial records** ({', '.join(missing)}): "
            "those trials are missing from every table and figure below.",
            "",
        ]
    if tp.exists():
        sec, snip = _table_plane_section(tp)
        lines += sec
        snippet += snip
    sec, snip = _sweeps_section(out, manifest, prefix)
    lines += sec
    snippet += snip
    if tables["gains"] is not None:
        sec, snip = gains_section(out, tables["gains"], prefix)
        lines += sec
        snippet += snip
    cmp_lines = comparison_section(out)  # 4. both methods on paper 000's region (its CSVs)
    lines += cmp_lines
    snippet += _snippet_comparison(out, prefix) if cmp_lines else []
    sens = sensitivity_section(out)  # 5. which of the robot's errors cost grasps
    lines += sens
    snippet += _snippet_sensitivity(sens, prefix)
    sec, snip = tune_section(out, prefix)  # 6. the tuned gains (naograsp tune studies)
    lines += sec
    snippet += snip
    path = out / "report.md"
    write_text(path, "\n".join(lines) + "\n")
    write_text(out / README_RESULTS, "\n".join(snippet) + "\n")
    return path


def _heads(manifest: dict | None, prefix: str) -> tuple[list[str], list[str]]:
    """The report's title (with the code's revision) and the README section's first lines."""
    lines = ["# naograsp reproduction report", ""]
    if manifest:
        lines += [
            f"naograsp git revision `{manifest.get('git', {}).get('revision', '?')}`; "
            f"package versions in each campaign's `manifest.json`. Every number and every "
            "verdict below is computed from the CSVs in this directory (`naograsp report DIR`).",
            "",
        ]
    snippet = [
        "## Results",
        "",
        f"Computed by `naograsp report` from the campaign data in `{prefix.rstrip('/') or '.'}`; "
        f"full report: [`{prefix}report.md`]({prefix}report.md).",
        "",
    ]
    return lines, snippet


def _table_plane_section(tp: Path) -> tuple[list[str], list[str]]:
    """1. The table plane from the feet against paper 000's figure (report and README lines)."""
    v = (
        pd.to_numeric(
            read_csv(tp, ("table_normal_error_deg",))["table_normal_error_deg"],
            errors="coerce",
        )
        .dropna()
        .to_numpy()
    )
    if len(v) == 0:
        raise ReportError(f"{tp}: damaged (no value); rerun naograsp table-plane or reproduce")
    m, s = float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else 0.0
    tp_line = f"{m:.2f}° ± {s:.2f}° (n = {len(v)})"
    paper = paper000_table_normal_text()
    lines = [
        "## 1. Table plane from the feet (paper 000)",
        "",
        "| | ours | paper 000 |",
        "|---|---|---|",
        f"| angle between estimated and true table normal | {tp_line} | {paper} |",
        "",
        f"Ours differs from the paper's mean by {m - PAPER000_TABLE_NORMAL_DEG:+.2f}°. The "
        "`paper` realism profile (table tilt and leg-encoder offsets) was calibrated to the "
        "paper's figure (README, *Realism*), so this is an input we matched, not an independent "
        "result.",
        "",
    ]
    snippet = [
        f"**Paper 000 — table plane from the feet:** {tp_line} under the `paper` realism "
        f"profile (paper: {paper}; the profile was calibrated to it).",
        "",
    ]
    return lines, snippet


def _sweeps_section(out: Path, manifest: dict | None, prefix: str) -> tuple[list[str], list[str]]:
    """2. Both success maps, their comparison with paper 000 and with each other."""
    shoulder = shoulder_xy()
    lines = [
        "## 2. Virtual-thumb grasping success map (paper 000, Fig. 1(c))",
        "",
        *cause_rule_lines(),
    ]
    sweeps = {}
    for name, label in SWEEPS:
        sec, facts = sweep_section(out, name, label, shoulder)
        lines += sec
        sweeps[name] = facts
    lines += why_rates_differ(sweeps["sweep"], sweeps["sweep_ideal"], manifest or {})
    return lines, snippet_sweeps(sweeps, prefix)


def _snippet_comparison(out: Path, prefix: str) -> list[str]:
    """The comparison's headline from the compare.json that `comparison_section` just wrote."""
    res = read_json(out / REPRODUCE_DIR / "compare.json")
    if not res:
        return []
    rates = "; ".join(
        f"`{m}` {r['k']}/{r['n']} = {100 * r['success_rate']:.0f} % (95 % CI "
        f"{100 * r['ci_low']:.0f}–{100 * r['ci_high']:.0f} %)"
        for m, r in res["per_method"].items()
    )
    return [
        f"**Both methods on paper 000's region** (the same {res['n_positions']} cubes and seeds, "
        f"`{res['realism']}` realism): {rates}.",
        "",
        *[f"- {pair_sentence(p, res['alpha'])}" for p in res["pairs"]],
        "",
        f"![success maps, both methods]({prefix}{REPRODUCE_DIR}/success_maps.png)",
        "",
    ]


def _snippet_sensitivity(section: list[str], prefix: str) -> list[str]:
    """The README's lines on the sensitivity study: its verdict sentences and its figure."""
    verdicts = [ln for ln in section if ln.startswith(("The single effect", "No single effect"))]
    if not section:
        return []
    return [
        "**Which of the robot's errors cost grasps** (the virtual thumb's sweep with each effect "
        "of the `paper` realism alone, at the ideal sweep's cubes and seeds; "
        f"[`{prefix}sensitivity/sensitivity.csv`]({prefix}sensitivity/sensitivity.csv)). "
        + " ".join(verdicts),
        "",
        f"![sensitivity]({prefix}sensitivity/sensitivity.png)",
        "",
    ]


def _link_prefix(out: Path) -> str:
    """How README.md (at the current directory) links into `out`."""
    try:
        rel = out.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        return f"{out.resolve()}/"
    return "" if str(rel) == "." else f"{rel.as_posix()}/"


def is_campaign(directory: Path) -> bool:
    """``directory`` is one campaign (per-trial records or a study's manifest), not a
    reproduction's directory of campaigns."""
    manifest = read_json(Path(directory) / "manifest.json")
    return (directory / "trials").is_dir() or bool(
        isinstance(manifest, dict) and manifest.get("study")
    )


def rebuild_campaign(directory: Path) -> Path:
    """One campaign's outputs rebuilt from its per-trial records, as its command wrote them
    (``CAMPAIGN_OUTPUTS``); the path of its result file. ReportError for a directory that is
    not one of those."""
    directory = Path(directory)
    manifest = read_json(directory / "manifest.json")
    study = manifest.get("study") if isinstance(manifest, dict) else None
    if study not in CAMPAIGN_OUTPUTS:
        if isinstance(study, str) and study.startswith("compare-methods (reproduce"):
            raise ReportError(
                f"{directory} is the method comparison of a reproduction (its virtual-thumb "
                f"trials are in ../sweep); run naograsp report on {directory.parent}"
            )
        raise ReportError(
            f"{directory}: no manifest.json naming the command that wrote it (got study "
            f"{study!r}); naograsp report rebuilds {', '.join(CAMPAIGN_OUTPUTS)} and reproduce "
            "directories"
        )
    args = manifest.get("arguments") or {}
    if study == "sweep-grid":
        if rebuild_sweep(directory) is None:
            raise ReportError(f"{directory} holds no trial records (trials/*.json)")
    else:
        df = campaign_table(directory)
        if df is None:
            raise ReportError(f"{directory} holds no trial records (trials/*.json)")
        if study == "compare-gains":
            tasks = tuple(args.get("tasks") or TASKS)
            write_gain_outputs(df, directory, tasks, tuple(args.get("strategies") or STRATEGIES))
        else:
            cfg = NaograspConfig.model_validate(manifest["config"])
            write_comparison(df, directory, cfg, tuple(args["methods"]))
    return directory / CAMPAIGN_OUTPUTS[study]

"""`naograsp tune`'s files (issue 20): best.toml (a config `trial`, `compare-gains` and
`reproduce` take), trials.csv (Optuna's trials table with the derived gains), Optuna's matplotlib
figures, the validation's validation.json / validation.md and summary.json."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from naograsp.campaign.store import write_bytes_atomic, write_json_atomic
from naograsp.experiment.config import NaograspConfig

# ------------------------------------------------------------------------------ best.toml


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"not a TOML number: {v!r}")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is a JSON string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def to_toml(data: dict[str, Any], comments: dict[str, str] | None = None) -> str:
    """``data`` (nested dicts of numbers, strings, booleans and lists; None values left out) as
    TOML tables, ``[a.b]`` for nested dicts; ``comments``: a line above a table, by dotted name."""
    comments = comments or {}
    lines: list[str] = []

    def table(prefix: str, d: dict[str, Any]) -> None:
        scalars = {k: v for k, v in d.items() if v is not None and not isinstance(v, dict)}
        if scalars:
            if prefix:
                if lines:
                    lines.append("")
                if prefix in comments:
                    lines.append(f"# {comments[prefix]}")
                lines.append(f"[{prefix}]")
            for k, v in scalars.items():
                lines.append(f"{k} = {_toml_value(v)}")
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines) + "\n"


def best_config_data(base: NaograspConfig, task: str, values: dict[str, float]) -> dict[str, Any]:
    """The tuned run's config as a TOML-able dict: what ``base`` (the tune's config: Table I's
    start, the tuned gain as the trial's) sets beyond the defaults, and the tuned
    ``[mbt.tasks.<task>]`` values."""
    data = base.model_dump(mode="json", exclude_defaults=True)
    data.setdefault("trial", {})
    data["trial"]["method"] = base.trial.method
    data["trial"]["gain"] = base.trial.gain
    data["trial"]["realism"] = base.trial.realism
    mbt = json.loads(json.dumps(base.mbt))
    tasks = mbt.setdefault("tasks", {})
    tasks[task] = {**tasks.get(task, {}), **{k: float(v) for k, v in values.items()}}
    data["mbt"] = mbt
    return data


def write_best_toml(
    path: Path, base: NaograspConfig, task: str, values: dict[str, float], header: list[str]
) -> Path:
    """best.toml: ``header`` lines as comments, then ``best_config_data``."""
    data = best_config_data(base, task, values)
    text = (
        "".join(f"# {h}\n" for h in header)
        + "\n"
        + to_toml(
            data,
            {
                f"mbt.tasks.{task}": f"tuned by naograsp tune ({base.trial.gain} law of the {task} task)"
            },
        )
    )
    write_bytes_atomic(path, text.encode("utf-8"))
    return path


# ------------------------------------------------------------------------------ trials.csv


def write_trials_csv(study, path: Path) -> Path:
    """Optuna's ``trials_dataframe`` (params, values, state, constraints, and the derived gains
    as ``user_attrs_*``), the per-seed lists left out (they are in the study)."""
    df = study.trials_dataframe()
    df = df.drop(columns=[c for c in df.columns if c == "user_attrs_per_seed"])
    write_bytes_atomic(path, df.to_csv(index=False).encode("utf-8"))
    return path


# ------------------------------------------------------------------------------ figures


def write_tune_plots(study, out: Path, n_objectives: int) -> dict[str, str]:
    """Optuna's matplotlib figures as PNG (Agg): optimization_history.png, param_importances.png
    (needs at least 2 complete trials with varying values), pareto_front.png (two objectives).
    Returns {figure: file name or the reason it was not drawn}."""
    import matplotlib

    matplotlib.use("Agg")
    import warnings

    import matplotlib.pyplot as plt
    import optuna.visualization.matplotlib as vis
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    names = ["mean convergence time (s)", "second objective"][:n_objectives]
    target = (lambda t: t.values[0]) if n_objectives > 1 else None
    jobs = {
        "optimization_history.png": lambda: vis.plot_optimization_history(
            study, target=target, target_name=names[0]
        ),
        "param_importances.png": lambda: vis.plot_param_importances(
            study, target=target, target_name=names[0]
        ),
    }
    if n_objectives > 1:
        jobs["pareto_front.png"] = lambda: vis.plot_pareto_front(study, target_names=names)
    written: dict[str, str] = {}
    for name, draw in jobs.items():
        if name == "param_importances.png" and (
            len(done) < 2 or len({t.values[0] for t in done}) < 2
        ):
            written[name] = "not drawn: fewer than 2 complete trials with different values"
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Optuna's ExperimentalWarning for the plots
                ax = draw()
            fig = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
            fig.set_size_inches(9.0, 5.0)  # Optuna's legend sits beside the axes
            fig.tight_layout()
            fig.savefig(out / name, dpi=120)
            plt.close(fig)
            written[name] = name
        except (ValueError, RuntimeError, ZeroDivisionError) as e:
            written[name] = f"not drawn: {e}"
    return written


# ------------------------------------------------------------------------------ validation


def write_validation(out: Path, stats: dict[str, Any], gains: dict[str, float]) -> str:
    """validation.json and validation.md (from ``stats``); the markdown."""
    write_json_atomic(out / "validation.json", {**stats, "tuned_gains": gains})
    t, b = stats["tuned"], stats["table1"]
    lo, hi = stats["improvement_s_ci95"]
    rlo, rhi = stats["improvement_rel_ci95"]

    def f(x: Any, spec: str = ".2f") -> str:
        return "–" if x is None else format(x, spec)

    rows = [
        ("mean convergence time (s)", f(t["mean_convergence_time_s"]), f(b["mean_convergence_time_s"])),
        ("median convergence time (s)", f(t["median_convergence_time_s"]), f(b["median_convergence_time_s"])),
        ("task converged", f"{t['n_converged']}/{t['n']}", f"{b['n_converged']}/{b['n']}"),
        ("lost the cube (lost_target)", str(t["n_lost_target"]), str(b["n_lost_target"])),
        ("unconfirmed in clear view", str(t["n_unconfirmed_clear_view"]), str(b["n_unconfirmed_clear_view"])),
        ("grasp succeeded", f"{t['n_success']}/{t['n']}", f"{b['n_success']}/{b['n']}"),
        ("longest coast (s)", f(t["longest_coast_s"]), f(b["longest_coast_s"])),
        ("confirmed share, mean (min)",
         f"{f(t['confirmed_share_mean'], '.3f')} ({f(t['confirmed_share_min'], '.3f')})",
         f"{f(b['confirmed_share_mean'], '.3f')} ({f(b['confirmed_share_min'], '.3f')})"),
    ]  # fmt: skip
    gains_s = ", ".join(f"{k} = {v:.4g}" for k, v in gains.items())
    md = [
        f"# Validation of the tuned {stats['task']} gains",
        "",
        f"Tuned gains: {gains_s}.",
        f"{len(stats['seeds'])} fresh seeds (none of the tuning's), the same for both arms; a run "
        f"whose task did not converge counts at the task's limit ({stats['time_limit_s']:g} s).",
        "",
        "| | tuned | Table I |",
        "|---|---|---|",
        *[f"| {a} | {x} | {y} |" for a, x, y in rows],
        "",
        f"Improvement (Table I minus tuned): {stats['improvement_s']:.2f} s "
        f"(95 % CI {lo:.2f} to {hi:.2f} s), {100 * stats['improvement_rel']:.1f} % "
        f"(95 % CI {100 * rlo:.1f} to {100 * rhi:.1f} %); {stats['ci_method']}.",
        "",
    ]
    text = "\n".join(md)
    write_bytes_atomic(out / "validation.md", text.encode("utf-8"))
    return text


# ------------------------------------------------------------------------------ summary.json


def write_summary(out: Path, summary: dict[str, Any]) -> Path:
    """summary.json: the tune's summary (``experiment.tune.run_tune``'s, with the figures and
    the validation's numbers)."""
    return write_json_atomic(Path(out) / "summary.json", summary)

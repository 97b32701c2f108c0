"""`naograsp tune`: the Optuna search of one mbt task's switching or adaptive gains (issue 20);
checks every option, the output, the workers and the storage, then calls
``naograsp.commands.tune``."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from naograsp.cli.app import (
    SEED_MAX,
    ConfigOpt,
    QuietOpt,
    SchedulerOpt,
    WorkersOpt,
    app,
    bad_input,
    campaign_preflight,
    load,
    path_option,
)


class _Bar:
    """The study's rich progress bar: complete trials of the target, ETA, best value so far."""

    def __init__(self, label: str) -> None:
        from naograsp.campaign.progress import progress_bar

        self.bar = progress_bar("best {task.fields[best]}")
        self.label, self.task = label, None

    def __call__(self, n: int, total: int, best: float | None) -> None:
        shown = "–" if best is None else f"{best:.3f} s"
        if self.task is None:
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total, completed=n, best=shown)
        self.bar.update(self.task, completed=n, best=shown)

    def stop(self) -> None:
        if self.task is not None:
            self.bar.stop()


@app.command("tune")
def tune(
    method: Annotated[str, typer.Option(help="The method whose gains are tuned: mbt.")] = "mbt",
    task: Annotated[str, typer.Option(help="visibility | pregrasp | grasp")] = "visibility",
    strategy: Annotated[
        str, typer.Option(help="switching (eq. 5) | adaptive (eq. 7)")
    ] = "adaptive",
    trials: Annotated[
        int,
        typer.Option(
            help="Complete Optuna trials in the study in all (with --resume: "
            "counting those already there)."
        ),
    ] = 100,
    seeds: Annotated[int, typer.Option(help="Runs per candidate (the same seeds for all).")] = 5,
    realism: Annotated[
        str, typer.Option(help="ideal | paper | paper:EFFECT+... (only those effects)")
    ] = "paper",
    storage: Annotated[
        str | None,
        typer.Option(
            help="Optuna RDB storage URL (sqlite:///..., postgresql://..., "
            "mysql://...) [default: sqlite:///OUT/tune.db]."
        ),
    ] = None,
    study: Annotated[
        str | None, typer.Option(help="Study name [default: METHOD-TASK-STRATEGY-REALISM].")
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the study of this name in the storage.")
    ] = False,
    seed: Annotated[int, typer.Option(help="Sampler and seeds' seed.", min=0, max=SEED_MAX)] = 0,
    second_objective: Annotated[
        str | None, typer.Option(help="peak_joint_speed | overshoot: a Pareto front.")
    ] = None,
    validation_seeds: Annotated[
        int, typer.Option(help="Fresh seeds for the best gains against Table I's (0: none).")
    ] = 40,
    config: ConfigOpt = None,
    out: Annotated[Path, path_option("Output directory.")] = Path("runs/tune"),
    quiet: QuietOpt = False,
) -> None:
    """Tune one mbt task's switching or adaptive gains with Optuna: fastest mean convergence from
    Table I's start, no lost cube, no lost confirmation, every seed converged (issue 20)."""
    from naograsp.campaign.options import RunOptions
    from naograsp.experiment.tune import TuneRequest, check_request, check_study

    req = TuneRequest(
        method, task, strategy, trials, seeds, storage, study, second_objective, validation_seeds
    )
    with bad_input():
        check_request(req)
    cfg = load(config, trial=dict(method="mbt", realism=realism))
    n_workers = campaign_preflight([], out, resume, workers, scheduler)
    opts = RunOptions(out, seed, n_workers, scheduler, resume, quiet)
    with bad_input():
        check_study(cfg, opts, req)
    from naograsp.commands import tune as run

    t0 = time.perf_counter()
    bar = None if quiet else _Bar(f"tune {task}/{strategy}")
    try:
        with bad_input():
            s = run(cfg, opts, req, progress=bar)
    finally:
        if bar is not None:
            bar.stop()
    gains = ", ".join(f"{k} = {v:.4g}" for k, v in s["best_gains"].items())
    typer.echo(
        f"best trial {s['best_trial']} of {s['n_complete']}"
        f"{'' if s['best_feasible'] else ' (NOT FEASIBLE)'}: {s['best_value']:.3f} s mean over "
        f"{len(s['tuning_seeds'])} seeds; {gains}; {out}/best.toml"
    )
    if "validation" in s:
        typer.echo((out / "validation.md").read_text())
    if not quiet:
        typer.echo(f"{time.perf_counter() - t0:.1f} s end to end", err=True)

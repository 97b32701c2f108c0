"""`naograsp sensitivity`: which of the robot's errors cost grasps (``commands.sensitivity``)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from naograsp.cli.app import (
    CampaignSeedOpt,
    ConfigOpt,
    QuietOpt,
    ResumeOpt,
    SchedulerOpt,
    WorkersOpt,
    app,
    bad_input,
    campaign_preflight,
    elapsed_line,
    load,
)


@app.command()
def sensitivity(
    positions: Annotated[
        int | None,
        typer.Option(help="Sampled cube positions [default: the config's, 50]."),
    ] = None,
    seed: CampaignSeedOpt = 0,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    config: ConfigOpt = None,
    out: Annotated[Path, typer.Option(help="Output directory.")] = Path("runs/sensitivity"),
    resume: ResumeOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """The virtual-thumb sweep on the ideal robot, with each effect of the `paper` realism alone
    and with all of them, at the same cubes and seeds: sensitivity.csv (Wilson CI, McNemar p vs
    ideal), sensitivity_causes.csv, sensitivity.png."""
    from naograsp.experiment.sensitivity import EFFECTS, check_sensitivity

    cfg = load(config, campaign=dict(positions=positions))
    n_workers = campaign_preflight([out / e for e in EFFECTS], out, resume, workers, scheduler)
    from naograsp.campaign import RunOptions
    from naograsp.commands import sensitivity as run

    t0 = time.perf_counter()
    with bad_input():
        check_sensitivity(cfg, out, cfg.campaign.positions, resume, seed)
        table = run(
            cfg,
            RunOptions(out, seed, n_workers, scheduler, resume, quiet),
            positions=cfg.campaign.positions,
        )
    for _, r in table.iterrows():
        p = (
            ""
            if r["mcnemar_p_vs_ideal"] != r["mcnemar_p_vs_ideal"]
            else (f"; McNemar p vs ideal {r['mcnemar_p_vs_ideal']:.3g}")
        )
        typer.echo(
            f"{r['effect']}: {r['successes']}/{r['n']} = {100 * r['rate']:.0f} % "
            f"(95 % CI {100 * r['ci_low']:.0f}-{100 * r['ci_high']:.0f} %){p}"
        )
    typer.echo(f"{out / 'sensitivity.csv'}")
    typer.echo(elapsed_line(t0, int(table["n"].sum()), n_workers, resume))

"""The command line's app: the shared options, the validation plumbing (bad input exits 2 with
one line), the checks every campaign command makes, and the entry point ``main``. The commands
are in ``single`` (scene, trial, table-plane, bench) and ``campaigns`` (sweep-grid,
compare-gains, compare-methods, reproduce, report)."""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(
    help="Simulated vision-based grasping with the Nao humanoid: run trials, campaigns and the "
    "papers' figures.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts are plain text: "[default: …]" stays as written
)


def nonempty_path(value: str | Path) -> Path:
    """A path option's value, refused when empty: ``--out ""`` (an unset shell variable, say)
    would otherwise mean the current directory (``Path("")`` is ``.``); ``.`` says so."""
    if not str(value).strip():
        raise typer.BadParameter("empty path (for the current directory, write '.')")
    return Path(value)


def path_option(help: str) -> Any:
    """A path option (``--out``, ``--config``) that refuses an empty value (``nonempty_path``)."""
    return typer.Option(help=help, parser=nonempty_path, metavar="<path>")


SEED_MAX = 2**63 - 1
# Which command-line option sets which config key (for error messages).
OPTION_NAMES = {
    "trial.method": "--method",
    "trial.cube_xy": "--cube-x/--cube-y",
    "trial.seed": "--seed",
    "trial.realism": "--realism",
    "trial.perception": "--perception",
    "trial.gain": "--gain",
    "campaign.positions": "--positions",
    "campaign.repeats": "--repeats",
}
METHOD_HELP = "virtual-thumb | mbt | an installed plugin | module:Class  [default: virtual-thumb]"
RESUME_HELP = "Complete the campaign in --out: run only its missing trials (same settings)."
QUIET_HELP = "No progress bar and no summary line on stderr."

# Options shared by several commands (one declaration each).
PositionsOpt = Annotated[
    int | None,
    typer.Option(help="Sampled cube positions [default: the config's, 50]; not with --grid."),
]
GridOpt = Annotated[
    tuple[int, int] | None,
    typer.Option(help="Grid NX NY over the region instead of sampling.", min=1, max=100),
]
CampaignSeedOpt = Annotated[
    int, typer.Option(help="Campaign seed (positions and trial seeds).", min=0, max=SEED_MAX)
]
WorkersOpt = Annotated[
    int | None,
    typer.Option(help="Local worker processes [default: the available CPUs].", min=1),
]
SchedulerOpt = Annotated[
    str | None, typer.Option(help="Dask scheduler address, scheduler file, or 'local'.")
]
RealismOpt = Annotated[
    str | None, typer.Option(help="ideal | paper | paper:EFFECT+... (only those effects)")
]
PerceptionOpt = Annotated[str | None, typer.Option(help="vision | oracle")]
CubeXOpt = Annotated[float | None, typer.Option(help="Cube x in F_n (m), forward [default: 0.0].")]
CubeYOpt = Annotated[float | None, typer.Option(help="Cube y in F_n (m), left [default: -0.10].")]
ConfigOpt = Annotated[
    Path | None, path_option("TOML config file, or a packaged one by name: paper000, paper001.")
]
ResumeOpt = Annotated[bool, typer.Option("--resume", help=RESUME_HELP)]
QuietOpt = Annotated[bool, typer.Option("--quiet", help=QUIET_HELP)]
MethodsOpt = Annotated[
    str,
    typer.Option(
        help="Comma-separated methods: virtual-thumb, mbt, an installed plugin "
        "(entry-point group naograsp.methods) or module:Class."
    ),
]


def fail(msg: str) -> None:
    """One line on stderr, exit code 2."""
    typer.echo(f"naograsp: error: {msg}", err=True)
    raise typer.Exit(code=2)


def check_positions_or_grid(positions: int | None, grid: tuple[int, int] | None) -> None:
    """--positions and --grid exclude each other (exit 2 with both)."""
    if positions is not None and grid is not None:
        fail("--positions and --grid exclude each other: sample positions or lay a grid")


def note(msg: str) -> None:
    typer.echo(f"naograsp: {msg}", err=True)


@contextlib.contextmanager
def bad_input() -> Iterator[None]:
    """Turn the validation layer's and the campaign engine's refusals into ``fail``, and a
    campaign's Ctrl-C into one line saying how to complete it (exit 130)."""
    from naograsp.campaign import CampaignError, CampaignInterrupted
    from naograsp.campaign.store import CampaignLocked
    from naograsp.experiment.config import ConfigError

    try:
        yield
    except (ConfigError, CampaignError, CampaignLocked) as e:
        fail(str(e).splitlines()[0])
    except CampaignInterrupted as e:
        typer.echo(
            f"naograsp: interrupted: {e.n_done}/{e.n_total} trials on disk in {e.root}; run "
            "the same command with --resume to complete it",
            err=True,
        )
        raise typer.Exit(code=130) from None


def load(
    config: Path | None,
    cube_x: float | None = None,
    cube_y: float | None = None,
    methods: tuple[str, ...] | None = None,
    **over,
):
    """The validated config: ``config`` (None: defaults) with the command line's overrides
    (``trial=`` / ``campaign=`` dicts; None values are not overrides), each used by one of
    ``methods`` (None: the config's method)."""
    from naograsp.experiment.config import load_config

    with bad_input():
        return load_config(
            config, over, cube_x=cube_x, cube_y=cube_y, option_names=OPTION_NAMES, methods=methods
        )


def with_mbt_init(cfg, mbt_init: str | None):
    """The trial's settings, with ``--mbt-init`` over the config's ``[mbt.tracker] init``
    (exit 2 for an unknown mode, or for a method other than mbt)."""
    import dataclasses

    from naograsp.experiment.config import trial_settings
    from naograsp.methods.mbt.config import INIT_MODES

    settings = trial_settings(cfg)
    if mbt_init is None:
        return settings
    if mbt_init not in INIT_MODES:
        fail(f"--mbt-init: unknown mode {mbt_init!r}; choose one of: {', '.join(INIT_MODES)}")
    from naograsp.methods.registry import trial_options

    if "init" not in trial_options(settings.method):  # the method declares it (the mbt does)
        fail(f"--mbt-init: only for --method mbt, not {settings.method}")
    mc = dict(settings.method_config)
    mc["tracker"] = {**mc.get("tracker", {}), "init": mbt_init}
    return dataclasses.replace(settings, method_config=mc)


def _version(value: bool) -> None:
    if value:
        from naograsp import __version__

        typer.echo(f"naograsp {__version__}")
        raise typer.Exit()


class _NoteHandler(logging.Handler):
    """The library's notes and warnings (loggers ``naograsp.*``: a clipped grid, a MuJoCo
    warning) as ``naograsp: ...`` lines on stderr."""

    def emit(self, record: logging.LogRecord) -> None:
        typer.echo(f"naograsp: {record.getMessage()}", err=True)


def _notes_to_stderr() -> None:
    log = logging.getLogger("naograsp")
    if not any(isinstance(h, _NoteHandler) for h in log.handlers):
        log.addHandler(_NoteHandler(logging.INFO))
        log.setLevel(logging.INFO)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="Print the version and exit.", callback=_version, is_eager=True
        ),
    ] = False,
) -> None:
    """Simulated vision-based grasping with the Nao humanoid."""
    _notes_to_stderr()


def campaign_preflight(
    outs: list[Path], out_option: Path, resume: bool, workers: int | None, scheduler: str | None
) -> int:
    """Checks shared by the campaign commands, cheapest first; the number of workers to use."""
    from naograsp.campaign import store
    from naograsp.experiment.preflight import check_output_dir, check_scheduler, resolve_workers

    with bad_input():
        check_output_dir(out_option)
        for d in outs:
            if d.is_dir():
                check_output_dir(d)
            if not resume and d.is_dir() and store.load_done(d):
                fail(
                    f"--out: {d} already holds a campaign; pass --resume to complete it or "
                    "choose another directory"
                )
        n, capped = resolve_workers(workers, scheduler)
        check_scheduler(scheduler)
    if capped:
        note(capped)
    return n


# ------------------------------------------------------------------------------------------
# Entry point
# ------------------------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(text.split())


def main(argv: list[str] | None = None) -> int:
    """``naograsp``: run the app, with typer's own parsing errors as one line and exit code 2
    (instead of a framed multi-line box)."""
    try:
        rv: Any = app(args=argv, prog_name="naograsp", standalone_mode=False)
    except typer.Abort:
        typer.echo("naograsp: aborted", err=True)
        return 130
    except Exception as e:  # the framework's UsageError family: duck-typed across typer versions
        if not (hasattr(e, "format_message") and hasattr(e, "exit_code")):
            raise
        if type(e).__name__ == "NoArgsIsHelpError":  # `naograsp` alone: the help, exit 2
            typer.echo(e.format_message(), err=True)
            return int(e.exit_code)
        typer.echo(f"naograsp: error: {_one_line(e.format_message())}", err=True)
        return int(e.exit_code)
    return rv if isinstance(rv, int) else 0


def elapsed_line(t0: float, trials: int | None, workers: int, resumed: bool) -> str:
    """How long a campaign command took end to end (worker start-up included) and, for a run
    that did all its trials, its throughput."""
    s = time.perf_counter() - t0
    line = f"{s:.1f} s end to end with {workers} worker{'s' if workers > 1 else ''}"
    if trials and not resumed:
        line += f": {trials} trials, {trials / s:.2f} trials/s"
    return line

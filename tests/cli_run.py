"""The `naograsp` command run in this process: ``naograsp.cli.main`` (the console script's entry
point, with its one-line handling of the framework's usage errors) with stdout and stderr
captured and the working directory set, so that a bad-input case costs milliseconds instead of
a Python start-up (~1.4 s a subprocess here). ``subprocess_cli`` is the real process, for the
few cases that must see one (the console script, exit codes through the OS)."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass
class CliResult:
    returncode: int
    stdout: str
    stderr: str

    def error_lines(self) -> list[str]:
        return [ln for ln in self.stderr.splitlines() if ln.strip()]


def cli(args, cwd: Path | None = None) -> CliResult:
    """``naograsp ARGS`` in this process (from ``cwd``), its exit code and output."""
    from naograsp.cli import main

    out, err = io.StringIO(), io.StringIO()
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main([str(a) for a in args])
            except SystemExit as e:  # typer.Exit inside a callback, say
                rc = e.code if isinstance(e.code, int) else 1
    finally:
        os.chdir(old)
    return CliResult(int(rc), out.getvalue(), err.getvalue())


def subprocess_cli(args, cwd: Path, timeout: float = 120) -> CliResult:
    """``python -m naograsp.cli ARGS`` in a new process."""
    env = dict(os.environ, COLUMNS="200")
    r = subprocess.run(
        [sys.executable, "-m", "naograsp.cli", *[str(a) for a in args]],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env=env,
    )
    return CliResult(r.returncode, r.stdout, r.stderr)


def stub_reach(monkeypatch) -> None:
    """A small fixed reach grid instead of the ~3 s kinematic one for the sweeps a test runs
    in this process (tests about the campaign plumbing, not the reach)."""
    import numpy as np

    from naograsp.experiment.reach import ReachGrid

    xs, ys = np.linspace(-0.1, 0.1, 5), np.linspace(-0.2, 0.1, 4)
    grid = ReachGrid(xs, ys, np.arange(20).reshape(4, 5) % 2 == 0)

    class _Done:
        def result(self) -> ReachGrid:
            return grid

    monkeypatch.setattr("naograsp.experiment.studies.sweep_reach_job", lambda *a, **k: _Done())

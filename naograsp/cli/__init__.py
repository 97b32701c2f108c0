"""The `naograsp` command line: a thin layer over the library API.

Every option and config value is checked before any work is done — values by
``naograsp.experiment.config`` (pydantic), the output path, workers and scheduler by
``naograsp.experiment.preflight`` — and bad input, typer's own parsing errors included, exits
with code 2 and one line naming the option or key, without creating anything. The work itself is
``naograsp.commands``' (and ``naograsp.experiment.trial``'s, ``naograsp.bench``'s); the lines
printed come from ``naograsp.reports``. ``app`` holds the shared options and the entry point,
``single``, ``campaigns``, ``tune``, ``sensitivity`` and ``robots`` the commands (registered on import, in
this order).
"""

# Importing a command module registers its commands; the help lists them in this order.
from naograsp.cli import single  # noqa: F401  (scene, trial, table-plane, bench)

# isort: split
from naograsp.cli import campaigns  # noqa: F401  (the campaign commands)

# isort: split
from naograsp.cli import tune  # noqa: F401  (the gain tuning)

# isort: split
from naograsp.cli import sensitivity  # noqa: F401  (the sensitivity study)

# isort: split
from naograsp.cli import robots  # noqa: F401  (serve-naoqi)
from naograsp.cli.app import app, main

__all__ = ["app", "main"]

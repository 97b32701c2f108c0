"""The one place that locates the files shipped with naograsp.

The default configs (``naograsp/configs/*.toml``) and the robot model (``naograsp/scenes/nao.xml``)
are package data: they are inside the wheel and found through ``importlib.resources``, so a plain
``pip install .`` works from any directory. In a checkout, the top-level ``configs/`` and
``scenes/`` are symbolic links to these directories. A user's own ``--config`` file can be any
path; only the defaults are resolved here.
"""

from __future__ import annotations

import atexit
import contextlib
from importlib import resources
from pathlib import Path

_PACKAGE = resources.files("naograsp")
_EXTRACTED = contextlib.ExitStack()  # only used when the package is not on a file system (zip)
atexit.register(_EXTRACTED.close)


def shipped_file(relative: str) -> Path:
    """A real file-system path to a file shipped inside the package (``"configs/mbt.toml"``).

    MuJoCo and Pinocchio need paths, not streams; ``importlib.resources.as_file`` gives one even
    for a zipped package (extracted once, removed at exit)."""
    resource = _PACKAGE.joinpath(relative)
    if isinstance(resource, Path):
        return resource
    return _EXTRACTED.enter_context(resources.as_file(resource))


def config_file(name: str) -> Path:
    """One of the default config files: ``config_file("mbt.toml")``."""
    return shipped_file(f"configs/{name}")


PACKAGE_DIR = Path(__file__).resolve().parent
CONFIGS_DIR = config_file("realism.toml").parent
NAO_XML = shipped_file("scenes/nao.xml")
SCENES_DIR = NAO_XML.parent

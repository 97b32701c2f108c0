"""``manifest.json``: what a campaign ran, with which code, packages and machine.

The caller's fields (resolved config, seed, arguments) are merged with the engine's facts; every
(re)start of the campaign appends one entry to ``runs``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from . import store
from .specs import TrialSpec

MANIFEST_PACKAGES = (
    "numpy",
    "mujoco",
    "pin",
    "opencv-python-headless",
    "dask",
    "distributed",
    "pandas",
    "naograsp",
)


def _package_versions() -> dict[str, str | None]:
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in MANIFEST_PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    if out.get("naograsp") is None:
        try:
            import naograsp

            out["naograsp"] = getattr(naograsp, "__version__", None)
        except Exception:  # noqa: BLE001
            pass
    return out


def _git_info() -> dict[str, Any]:
    pkg_dir = Path(__file__).resolve().parent
    info: dict[str, Any] = {"revision": None, "dirty": None}
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=pkg_dir,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        info["revision"] = rev.stdout.strip() or None
        st = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=pkg_dir,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        info["dirty"] = bool(st.stdout.strip())
    except Exception:  # noqa: BLE001 - not a checkout, git missing, ...
        pass
    return info


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def build_manifest(
    specs: Sequence[TrialSpec],
    fn_path: str,
    workers: int,
    scheduler: str | None,
    extra: Mapping[str, Any] | None,
    previous: Mapping[str, Any] | None,
    n_todo: int,
    timeout_wall_s: float | None,
) -> dict[str, Any]:
    """Manifest = caller's fields + engine facts; ``runs`` lists every (re)start."""
    configs: dict[str, Any] = {}
    for s in specs:
        configs.setdefault(s.config_hash, s.config)
    run_info = {
        "started_at": _now(),
        "n_todo": n_todo,
        "workers": workers,
        "scheduler": scheduler,
        "timeout_wall_s": timeout_wall_s,
        "host": platform.node(),
        "pid": os.getpid(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": _package_versions(),
        "git": _git_info(),
    }
    m: dict[str, Any] = dict(previous) if previous else {}
    if not previous:
        m.update(
            {
                "created_at": run_info["started_at"],
                "fn_path": fn_path,
                "n_trials": len(specs),
                "config_hashes": sorted(configs),
                "python": run_info["python"],
                "packages": run_info["packages"],
                "git": run_info["git"],
            }
        )
        if len(configs) == 1:
            m["config_hash"] = next(iter(configs))
            m.setdefault("config", next(iter(configs.values())))
        else:
            m.setdefault("configs", configs)
    m["n_trials"] = len(specs)
    if extra:
        m.update(store.to_jsonable(dict(extra)))
    m["runs"] = [*list(m.get("runs", [])), run_info]
    return m

"""Install the example controller (examples/blob_servo.py) as a plugin the way a package does:
a distribution's metadata with an entry point in the ``naograsp.methods`` group, here in a
temporary site directory put on sys.path (and PYTHONPATH, for subprocesses)."""

import importlib
import os
import sys
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PLUGIN = "blob-servo"
TARGET = "examples.blob_servo:BlobServo"


def write_site(site: Path) -> Path:
    dist = site / "naograsp_example_plugins-0.1.dist-info"
    dist.mkdir(parents=True, exist_ok=True)
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: naograsp-example-plugins\nVersion: 0.1\n"
    )
    (dist / "entry_points.txt").write_text(f"[naograsp.methods]\n{PLUGIN} = {TARGET}\n")
    return site


@contextmanager
def installed(site: Path):
    """The example plugin installed (in this process and in the processes it starts)."""
    from naograsp.methods import registry

    write_site(site)
    old_path, old_env = list(sys.path), os.environ.get("PYTHONPATH")
    sys.path[:0] = [str(site), str(REPO)]
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(site), str(REPO), *([old_env] if old_env else [])]
    )
    importlib.invalidate_caches()
    registry.resolve.cache_clear()
    try:
        yield site
    finally:
        sys.path[:] = old_path
        if old_env is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old_env
        importlib.invalidate_caches()
        registry.resolve.cache_clear()

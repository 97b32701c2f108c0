"""Trial records and traces are bit-identical to a committed reference (issue 11: "Trial records
unchanged by the speed work").

A handful of fixed trials -- virtual-thumb and mbt, ``ideal`` and ``paper`` realism, vision (and
one oracle mbt), a few seeds and cube positions inside the start view, each mbt gain at its
default position, one ``configs/paper001.toml`` trial through ``studies.compare_gains_config``
-- are run and their records (minus wall-clock fields) and traces compared with
``tests/data/records_reference.json.gz``, floats exactly (``repr`` round-trips a float64). The
records are stored in full; a trace (thousands of floats) by a digest of each row and of each
column of its canonical form (keys, then ``repr`` of the values), so that a difference names the
first row and the columns that changed while the reference stays small.

Wall-clock fields are left out: every key ending in ``_wall_s`` (the reference was written when
the tracker's per-frame cost was still ``tracker_ms_*``, left out then too). One trial keeps its frames and
their annotated images are compared by digest.

Regenerate the reference (only for a change that is meant to alter results, and say so in its
commit): ``python tests/test_records_unchanged.py --write``.

The reference holds the bits of the machine it was written on (numpy 2.4 with OpenBLAS's FMA
kernels, MuJoCo 4.0.1, x86-64 with AVX2): another CPU, BLAS or MuJoCo build may change the last
bits of a trial, and a closed loop spreads them. On such a machine, write the reference from the
commit before the change under test, then run this test on the change. The test skips, naming
the difference, where `records_reference.env.json` (libraries, CPU) does not match.

The committed reference was written from 01c7f6b (main before the speed work, with issues 8, 9,
10 and 13 merged) and the speed work was checked against it; rewritten for issue 23 (the edge
tracker compiled: the same outcomes and simulated times, floats changed in their last digits, e.g.
``final_error_px`` by ~1e-13) on MuJoCo 4.2.0.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

REFERENCE = Path(__file__).parent / "data" / "records_reference.json.gz"
ENVIRONMENT = Path(__file__).parent / "data" / "records_reference.env.json"


def environment() -> dict[str, str]:
    """What the reference's last bits depend on: the numerical libraries and the CPU."""
    import platform

    import cv2
    import mujoco
    import pinocchio

    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "machine": platform.machine(),
        "cpu": cpu,
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "pinocchio": pinocchio.__version__,
        "opencv": cv2.__version__,
    }


# (name, kind, parameters, slow). kind "trial": TrialSettings keywords; kind "paper001":
# configs/paper001.toml through compare_gains_config, with trial overrides.
TRIALS: list[tuple[str, str, dict[str, Any], bool]] = [
    ("vt-ideal-s0", "trial", dict(method="virtual-thumb"), False),
    (
        "vt-paper-s1-near",
        "trial",
        dict(method="virtual-thumb", realism="paper", seed=1, cube_xy=(-0.02, -0.04)),
        False,
    ),
    (
        "vt-paper-s2-mid",
        "trial",
        dict(method="virtual-thumb", realism="paper", seed=2, cube_xy=(0.0, -0.05)),
        False,
    ),
    ("mbt-exp-ideal-s0", "trial", dict(method="mbt", gain="exponential"), False),
    (
        "mbt-sw-paper-s1",
        "trial",
        dict(method="mbt", gain="switching", realism="paper", seed=1),
        False,
    ),
    (
        "mbt-ad-paper-s2",
        "trial",
        dict(method="mbt", gain="adaptive", realism="paper", seed=2),
        False,
    ),
    (
        "mbt-exp-paper-s3-near",
        "trial",
        dict(method="mbt", realism="paper", seed=3, cube_xy=(-0.02, -0.04)),
        False,
    ),
    ("mbt-exp-ideal-s4-mid", "trial", dict(method="mbt", seed=4, cube_xy=(0.0, -0.05)), False),
    (
        "mbt-oracle-paper-s5",
        "trial",
        dict(method="mbt", perception="oracle", realism="paper", seed=5),
        False,
    ),
    ("paper001-sw-s1000", "paper001", dict(gain="switching", seed=1000), False),
    (
        "vt-oracle-paper-s6",
        "trial",
        dict(method="virtual-thumb", perception="oracle", realism="paper", seed=6),
        False,
    ),
]
FRAMES_TRIAL = "mbt-exp-ideal-s0"  # its saved (annotated) frames are compared too


def _settings(kind: str, params: dict[str, Any]):
    from naograsp.experiment.trial import TrialSettings

    if kind == "trial":
        from naograsp.sim.scene import SceneConfig

        params = dict(params)
        if "cube_xy" in params:
            params["scene"] = SceneConfig(cube_xy=params.pop("cube_xy"))
        return TrialSettings(**params)
    from naograsp.experiment.config import load_config, trial_settings
    from naograsp.experiment.studies import compare_gains_config
    from naograsp.paths import CONFIGS_DIR

    cfg = compare_gains_config(load_config(CONFIGS_DIR / "paper001.toml"))
    trial = cfg.trial.model_copy(update=params)
    return trial_settings(cfg.model_copy(update={"trial": trial}))


def _wall_clock(key: str) -> bool:
    return key.endswith("_wall_s")


def _canon(v: Any) -> Any:
    """JSON-able value with floats as repr strings (exact), numpy scalars as Python ones."""
    if isinstance(v, dict):
        return {str(k): _canon(x) for k, x in v.items()}
    if isinstance(v, list | tuple | np.ndarray):
        return [_canon(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, bool) or v is None or isinstance(v, int | str):
        return v
    if isinstance(v, float):
        return "f" + repr(v) if math.isfinite(v) else "f" + str(v)
    raise TypeError(f"unexpected {type(v).__name__} in a record or trace")


def _digest(a: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(repr((a.shape, str(a.dtype))).encode())
    h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:32]


def _h(obj: Any) -> str:
    return hashlib.blake2b(json.dumps(obj).encode(), digest_size=8).hexdigest()


def trace_digests(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Digests of each row (its keys in order and values) and of each column (its values, None
    where a row lacks the key)."""
    canon = [_canon(r) for r in rows]
    keys = sorted({k for r in canon for k in r})
    return {
        "rows": [_h(list(r.items())) for r in canon],
        "columns": {k: _h([r.get(k) for r in canon]) for k in keys},
    }


def run_one(name: str, kind: str, params: dict[str, Any]) -> dict[str, Any]:
    from naograsp.experiment.trial import run_trial

    keep = name == FRAMES_TRIAL
    out = run_trial(_settings(kind, params), keep_frames=keep)
    rec = {k: v for k, v in out.record.items() if not _wall_clock(k)}
    res = {"record": _canon(rec), "trace": trace_digests(out.trace.rows)}
    if keep:
        res["frames"] = {k: _digest(v) for k, v in sorted(out.frames.items())}
    return res


def _load() -> dict[str, Any]:
    with gzip.open(REFERENCE, "rt") as f:
        return json.load(f)


def _first_difference(a: Any, b: Any, path: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}: {'missing' if k not in b else 'new'}"
            d = _first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} (reference) != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            d = _first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} (reference) != {b!r}"


@pytest.mark.parametrize(
    "name, kind, params",
    [
        pytest.param(n, k, p, marks=[pytest.mark.slow] if slow else [], id=n)
        for n, k, p, slow in TRIALS
    ],
)
def test_records_unchanged(name, kind, params):
    want = json.loads(ENVIRONMENT.read_text())
    have = environment()
    if want != have:  # another CPU or library build: other last bits, not another behaviour
        diff = {k: (want.get(k), have.get(k)) for k in want if want.get(k) != have.get(k)}
        pytest.skip(f"reference written on another build {diff}; regenerate it (module doc)")
    ref = _load()[name]
    got = run_one(name, kind, params)
    diff = _first_difference(ref["record"], got["record"], "record")
    assert diff is None, f"{name}: {diff}"
    cols = [
        k
        for k in set(ref["trace"]["columns"]) | set(got["trace"]["columns"])
        if ref["trace"]["columns"].get(k) != got["trace"]["columns"].get(k)
    ]
    diff = _first_difference(ref["trace"]["rows"], got["trace"]["rows"], "trace.rows")
    assert diff is None and not cols, f"{name}: {diff}; columns changed: {sorted(cols)}"
    assert ref.get("frames") == got.get("frames"), f"{name}: saved frames changed"


def write_reference() -> None:
    data = {}
    for name, kind, params, _ in TRIALS:
        data[name] = run_one(name, kind, params)
        r = data[name]["record"]
        n = len(data[name]["trace"]["rows"])
        print(f"{name}: {r.get('outcome')} sim {r.get('sim_time_s')} rows {n}")
    REFERENCE.parent.mkdir(parents=True, exist_ok=True)
    with gzip.open(REFERENCE, "wt", compresslevel=9) as f:
        json.dump(data, f, separators=(",", ":"), sort_keys=True)
    ENVIRONMENT.write_text(json.dumps(environment(), indent=1) + "\n")
    print(f"wrote {REFERENCE} ({REFERENCE.stat().st_size} bytes) and {ENVIRONMENT.name}")


if __name__ == "__main__":
    if "--write" not in sys.argv:
        sys.exit("usage: python tests/test_records_unchanged.py --write")
    write_reference()

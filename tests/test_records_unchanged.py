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

The reference holds the bits of the environment it was written in (`records_reference.env.json`:
the numerical libraries' versions -- those of ``requirements.lock`` -- and the CPU). Where the
environment matches, the comparison is bit for bit, as above. Where it does not (another CPU,
BLAS or library build: other last bits, which a closed loop spreads), the test does not skip: it
compares what a reproduction reads -- every outcome and non-float field exactly, the number of
trace rows, and the key figures within `TOLERANCES` (`_within_tolerance`):

- times (``sim_time_s``, ``converge_time_s`` and its per-phase values): 0.1 s = 2 control
  periods; an event decided by a threshold (convergence, contact) may move by a period when last
  bits differ, a changed behaviour moves it by seconds;
- the table's tilt: 1e-9 deg (drawn by numpy's generator before any physics: only another numpy
  could change it, in its last bits);
- ``cube_lift_m``: 1e-5 m, ``final_error_px``: 0.01 px, the pose and table-normal errors: 0.01 mm
  and 0.01 deg -- the precision the report prints such figures at, so a difference within them
  cannot change what `results/` reads. Measured: MuJoCo 4.1.0 against 4.2.0 (numpy 2.4.6, the
  same CPU), the 11 trials of 7f62bb9 had the same outcomes and trace lengths, and their floats
  differed by at most 2.1e-10 (``cube_lift_m``); these tolerances are 1e5 times that or more;
- other floats (a method's ``extra``) and the frames are not compared there (diagnostics,
  rendering-dependent).

Regenerate the reference (and its environment) after ``pip install -r requirements.lock``, so that
a fresh install from the lock compares bit for bit (README "Install").

History: written from 01c7f6b and the speed work checked against it; rewritten for issue 21's
random streams, for issue 23's compiled tracker (the same outcomes and simulated times, floats in
their last digits) and for issue 18's hand from SoftBank's URDF and the virtual thumb's grasp with
touch and encoder sensing (outcomes change: a new hand), in the lock's environment.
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
    ref = _load()[name]
    got = run_one(name, kind, params)
    if want != have:  # another CPU or library build: other last bits, not another behaviour
        env = {k: (want.get(k), have.get(k)) for k in want if want.get(k) != have.get(k)}
        diff = _within_tolerance(ref, got)
        assert diff is None, f"{name} (environment {env} differs: tolerances): {diff}"
        return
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


# Key figures compared within a tolerance where the environment differs (module doc: why).
TOLERANCES: dict[str, float] = {
    "sim_time_s": 0.1,
    "converge_time_s": 0.1,
    "table_tilt_deg": 1e-9,
    "cube_lift_m": 1e-5,
    "final_error_px": 0.01,
    "init_pose_error_mm": 0.01,
    "init_pose_error_deg": 0.01,
    "confirm_pose_error_mm": 0.01,
    "confirm_pose_error_deg": 0.01,
    "table_normal_error_deg": 0.01,
}
TRACE_ROWS_TOLERANCE = 2  # rows = control periods: as the times' 0.1 s


def _is_float(v: Any) -> bool:
    """A float as ``_canon`` writes it ("f" + repr)."""
    if not (isinstance(v, str) and v.startswith("f")):
        return False
    try:
        float(v[1:])
    except ValueError:
        return False
    return True


def _close(a: Any, b: Any, tol: float, path: str) -> str | None:
    """`a` (reference) and `b` within `tol` where both are floats (``_canon``'s "f..." strings),
    nested alike in lists and dicts, equal otherwise."""
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return f"{path}: keys {sorted(a)} (reference) != {sorted(b)}"
        return next((d for k in a if (d := _close(a[k], b[k], tol, f"{path}.{k}"))), None)
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} (reference) != {len(b)}"
        return next(
            (
                d
                for i, (x, y) in enumerate(zip(a, b, strict=True))
                if (d := _close(x, y, tol, f"{path}[{i}]"))
            ),
            None,
        )
    if _is_float(a) and _is_float(b):
        x, y = float(a[1:]), float(b[1:])
        if x == y or abs(x - y) <= tol:
            return None
        return f"{path}: {x!r} (reference) != {y!r}, more than {tol} apart"
    return None if a == b else f"{path}: {a!r} (reference) != {b!r}"


def _within_tolerance(ref: dict[str, Any], got: dict[str, Any]) -> str | None:
    """The first difference a reproduction would read (module doc), or None: the same keys, the
    key figures within `TOLERANCES`, other floats not compared, everything else equal, and the
    trace's length within `TRACE_ROWS_TOLERANCE` rows."""
    a, b = ref["record"], got["record"]
    if set(a) != set(b):
        return f"record keys: {sorted(set(a) ^ set(b))} only on one side"
    for k in a:
        # a float that is not a key figure: any value (tolerance inf); the rest exactly
        d = _close(a[k], b[k], TOLERANCES.get(k, math.inf), f"record.{k}")
        if d:
            return d
    n_ref, n_got = len(ref["trace"]["rows"]), len(got["trace"]["rows"])
    if abs(n_ref - n_got) > TRACE_ROWS_TOLERANCE:
        return f"trace: {n_ref} rows (reference) != {n_got}"
    return None


def test_the_tolerant_comparison_fails_where_a_reproduction_would_read_otherwise():
    """Hand-made records: a key figure moved by half its tolerance passes, by twice fails; an
    outcome, a key or the trace's length beyond its tolerance fails; other floats pass."""
    rec = {"outcome": "success", "cube_lift_m": "f0.05", "converge_time_s": {"grasp": "f2.5"}}
    ref = {"record": {**rec, "L_hat": ["f1.0"]}, "trace": {"rows": ["x"] * 10}}

    def got(rows: int = 10, **changes: Any) -> dict[str, Any]:
        return {"record": {**ref["record"], **changes}, "trace": {"rows": ["y"] * rows}}

    assert _within_tolerance(ref, got(cube_lift_m="f0.050005", L_hat=["f7.0"])) is None
    assert (
        _within_tolerance(
            ref,
            got(converge_time_s={"grasp": "f2.55"}),
        )
        is None
    )
    assert _within_tolerance(ref, got(rows=12)) is None
    assert "cube_lift_m" in _within_tolerance(ref, got(cube_lift_m="f0.05002"))
    assert "grasp" in _within_tolerance(ref, got(converge_time_s={"grasp": "f2.7"}))
    assert "outcome" in _within_tolerance(ref, got(outcome="dropped"))
    assert "trace" in _within_tolerance(ref, got(rows=13))
    assert "only on one side" in _within_tolerance(ref, got(extra_key=1))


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

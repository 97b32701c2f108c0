"""A trial's record (``trial.json``, a row of ``trials.csv``): assembled here, in one place.

The record of a trial, in the order of its keys:

1. `first_record` — what defines the trial (before the run; kept when the trial crashes);
2. after the run, `add_result`: the initial pose's errors (ground truth), then
   `method_fields` — what the method reports itself (no ground truth) — then the outcome
   (`declared_fields` for a failure the method declared, else the ground truth's
   ``scoring.score``), the simulator's wall times and the table normal's error (ground truth);
   or, for a crash, `sim_error_fields`;
3. `finish_record` — the defaults every record has and the run's wall time.

A robot without ground truth (NAOqi's) uses `first_record` (no tilt), `add_result` with no
``Scoring`` (the method's fields and a declared outcome only) and `finish_record`.
"""

from __future__ import annotations

import json
import traceback
from typing import TYPE_CHECKING, Any

from naograsp.methods.base import MethodResult, Trace
from naograsp.methods.registry import options as method_options

if TYPE_CHECKING:
    from naograsp.experiment.scoring import Scoring
    from naograsp.experiment.settings import TrialSettings

# ``MethodResult.extra`` entries scored against ground truth (scoring.init_pose_errors), never
# copied into the record themselves.
SCORED_EXTRA = ("init_cMo", "confirm_cMo")
# Every record has these keys (None when the trial did not get that far).
DEFAULTS = ("converge_time_s", "final_error_px", "table_normal_error_deg")


def first_record(
    settings: TrialSettings, table_tilt_deg: tuple[float, float] | None
) -> dict[str, Any]:
    """The trial's definition: method, cube, seed, realism, perception, gain (for a method that
    takes it: ``registry.options``), and
    the table's tilt (the configured one plus the realism's draw; None where unknown)."""
    return {
        "method": settings.method,
        "cube_xy": list(settings.scene.cube_xy),
        "seed": settings.seed,
        "realism": settings.realism,
        "perception": settings.perception,
        "gain": settings.gain if "gain" in method_options(settings.method) else None,
        "table_tilt_deg": None if table_tilt_deg is None else list(table_tilt_deg),
    }


def method_fields(result: MethodResult) -> dict[str, Any]:
    """What the method reports itself: its convergence time, final image error and every
    JSON-able ``extra`` (but those scored against ground truth, `SCORED_EXTRA`)."""
    out: dict[str, Any] = {
        "converge_time_s": result.converge_time_s,
        "final_error_px": result.final_error_px,
    }
    out.update({k: v for k, v in result.extra.items() if k not in SCORED_EXTRA and _jsonable(v)})
    return out


def declared_fields(result: MethodResult, robot_time: float) -> dict[str, Any]:
    """The outcome of a failure the method declared (unreachable, lost_target, timeout); {}
    when it declared none (the grasp is to be scored)."""
    if result.declared_outcome is None:
        return {}
    return {"outcome": result.declared_outcome, "success": False, "sim_time_s": robot_time}


def add_result(
    record: dict[str, Any], result: MethodResult, scoring: Scoring | None, robot_time: float
) -> None:
    """The run's fields, in the record's order (module doc); ``scoring`` None: no ground
    truth (only the method's fields and a declared outcome)."""
    if scoring is not None:
        record.update(scoring.pose_errors)
    record.update(method_fields(result))
    record.update(declared_fields(result, robot_time))
    if scoring is None:
        return
    record.update(scoring.outcome)
    record["physics_wall_s"] = scoring.physics_wall_s
    record["render_wall_s"] = scoring.render_wall_s
    record["noise_wall_s"] = scoring.noise_wall_s
    record["table_normal_error_deg"] = scoring.table_normal_error_deg


def sim_error_fields(exc: BaseException) -> dict[str, Any]:
    """A crash inside the trial: an outcome (``sim_error``), with the error and its traceback."""
    return {
        "outcome": "sim_error",
        "success": False,
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": traceback.format_exc(limit=8),
    }


def finish_record(record: dict[str, Any], trace: Trace, run_wall_s: float) -> None:
    """The robot time (the last trace row's, where no outcome set it), the run's wall time
    (every wall-clock field ends in ``_wall_s``) and the `DEFAULTS`."""
    record.setdefault("sim_time_s", float(trace.rows[-1]["t"]) if trace.rows else 0.0)
    record["run_wall_s"] = run_wall_s
    for k in DEFAULTS:
        record.setdefault(k, None)


def _jsonable(v: Any) -> bool:
    try:
        json.dumps(v)
        return True
    except TypeError:
        return False

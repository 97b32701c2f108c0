"""Time the 11 fixed trials of tests/test_records_unchanged.py with a checkout's code (serial).

    python bench/records_trials.py CHECKOUT         # e.g. . or a worktree of an older commit
    PYTHONPATH=OLD python bench/records_trials.py OLD   # an older checkout with this venv

Prints one JSON line: the code's path, wall and CPU seconds, total simulated seconds. Run the old
and the new code in alternation (the machine's speed drifts) and compare medians.
"""

import json
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")


def main() -> None:
    checkout = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else ".")
    sys.path.insert(0, os.path.join(checkout, "tests"))
    os.chdir(checkout)
    import test_records_unchanged as t

    import naograsp
    from naograsp.experiment.trial import run_trial

    sim = 0.0
    t0w, t0c = time.perf_counter(), time.process_time()
    for _name, kind, params, _ in t.TRIALS:
        sim += run_trial(t._settings(kind, params), keep_frames=False).record["sim_time_s"]
    print(
        json.dumps(
            {
                "code": naograsp.__file__,
                "wall_s": round(time.perf_counter() - t0w, 2),
                "cpu_s": round(time.process_time() - t0c, 2),
                "sim_s": round(sim, 1),
            }
        )
    )


if __name__ == "__main__":
    main()

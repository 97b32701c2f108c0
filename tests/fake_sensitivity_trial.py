"""A stand-in virtual-thumb trial for the sensitivity study's tests (no physics).

``run(spec)``: the outcome is a deterministic function of the trial's realism (the config's
``trial.realism``) and seed: a success when ``crc32("<realism>:<seed>") % 100`` is below the
realism's ``RATE`` (so the rows differ, and pair up by seed), else ``missed`` with a cause
drawn from the same hash (so the cause counts differ too)."""

from __future__ import annotations

import zlib

RATE = {"ideal": 80, "paper": 30, "paper:encoders": 40, "paper:tilt": 75}  # %, else 60
FAIL_CAUSES = ("height", "along_fingers", "pushed")


def run(spec) -> dict:
    realism = spec.config["trial"]["realism"]
    h = zlib.crc32(f"{realism}:{spec.params['seed']}".encode())
    ok = h % 100 < RATE.get(realism, 60)
    return {
        "outcome": "success" if ok else "missed",
        "success": ok,
        "realism": realism,
        "failure_cause": None if ok else FAIL_CAUSES[(h // 100) % len(FAIL_CAUSES)],
    }

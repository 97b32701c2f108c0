"""The mbt tracker's automatic initialiser (perception.auto_init: blob -> visible corners -> PnP,
accepted through the tracker) against the click initialisation (simulated clicks + PnP), over
seeds, in simulation.

    python bench/auto_init.py [--seeds 20] [--realism paper] [--json FILE]

Seed s: the cube at the default position (0, -0.10) moved by up to +/- 2 cm in x and y and turned
by a yaw in +/- 45 deg (uniform, from ``default_rng(s)``), the trial's seed s (its click errors,
its realism draws); one mbt trial with each initialiser (``[mbt.tracker] init``). From the runner's
scoring (the simulator's truth at the first image, up to the cube's symmetries): the initial
pose's error (PnP on the clicks or on the silhouette's corners: ``init_pose_error_*``), the first
pose the tracker confirmed (``confirm_pose_error_*``), and the outcome. Ground truth is read by
the runner's scoring, never by the method.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

import naograsp  # noqa: F401  (sets MUJOCO_GL for headless machines)
from naograsp.experiment.trial import TrialSettings, run_trial
from naograsp.sim.scene import SceneConfig

KEYS = ("init_pose_error_mm", "init_pose_error_deg", "confirm_pose_error_mm")
KEYS += ("confirm_pose_error_deg",)


def scene_for(seed: int) -> SceneConfig:
    rng = np.random.default_rng(seed)
    dx, dy = rng.uniform(-0.02, 0.02, 2)
    yaw = math.radians(rng.uniform(-45.0, 45.0))
    base = SceneConfig()
    return dataclasses.replace(
        base, cube_xy=(base.cube_xy[0] + dx, base.cube_xy[1] + dy), cube_yaw=yaw
    )


def one(seed: int, init: str, realism: str) -> dict:
    st = TrialSettings(
        method="mbt",
        scene=scene_for(seed),
        seed=seed,
        realism=realism,
        method_config={"tracker": {"init": init}},
    )
    rec = run_trial(st, keep_frames=False).record
    row = {"seed": seed, "init": init, "outcome": rec["outcome"]}
    row["cube_xy"] = [round(v, 4) for v in st.scene.cube_xy]
    row["cube_yaw_deg"] = round(math.degrees(st.scene.cube_yaw), 1)
    row.update({k: rec.get(k) for k in KEYS})
    row["lost_reason"] = rec.get("lost_reason")
    return row


def summary(rows: list[dict]) -> dict:
    out: dict = {}
    for init in ("clicks", "auto"):
        rs = [r for r in rows if r["init"] == init]
        s: dict = {"outcomes": {}}
        for r in rs:
            s["outcomes"][r["outcome"]] = s["outcomes"].get(r["outcome"], 0) + 1
        for k in KEYS:
            v = np.array([r[k] for r in rs if r[k] is not None], dtype=float)
            if len(v):
                s[k] = {
                    "median": round(float(np.median(v)), 2),
                    "p90": round(float(np.percentile(v, 90)), 2),
                    "max": round(float(v.max()), 2),
                    "n": len(v),
                }
        out[init] = s
    # per seed: the automatic initial pose's error minus the click one's (negative: auto better)
    for k in ("init_pose_error_mm", "init_pose_error_deg"):
        d = []
        for r in rows:
            if r["init"] != "auto" or r[k] is None:
                continue
            c = next(x for x in rows if x["init"] == "clicks" and x["seed"] == r["seed"])
            if c[k] is not None:
                d.append(r[k] - c[k])
        if d:
            out[f"auto_minus_clicks_{k}"] = {
                "median": round(float(np.median(d)), 2),
                "auto_better_seeds": int(sum(x < 0 for x in d)),
                "n": len(d),
            }
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--realism", default="paper")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    rows = []
    for seed in range(a.seeds):
        for init in ("clicks", "auto"):
            rows.append(one(seed, init, a.realism))
            print(json.dumps(rows[-1]), flush=True)
    s = summary(rows)
    s["realism"], s["seeds"] = a.realism, a.seeds
    print(json.dumps(s, indent=2))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "summary": s}, f, indent=1)


if __name__ == "__main__":
    main()

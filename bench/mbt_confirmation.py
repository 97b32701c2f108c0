"""The model-based servo on confirmed poses: the figures behind configs/mbt.toml's choices.

    python bench/mbt_confirmation.py init  [--seeds 20]            # default trial, ideal robot
    python bench/mbt_confirmation.py coast [--seeds 10] [--json F]  # compare-gains setting

``init``: the default trial (cube (0, -0.10), vision, ideal, exponential gain) over seeds 0..N-1:
the click + PnP initial pose error and the first confirmed pose's error against the simulator's
truth (the runner's scoring, ``init_pose_error_*`` / ``confirm_pose_error_*``), and the tracker's
error on every confirmed frame afterwards, per phase (truth recorded between frames through the
runner's ``sim_events`` hook).

``coast``: the compare-gains setting (``paper`` realism, head turned -0.27 rad: Table I's e0) with
the coasting bounds lifted (``max_coast_*_s`` = 100 s), the first N seeds of each gain in the
120-run campaign (``commands.compare_gains``), per run and phase: the longest stretch without a
confirmed pose, and the longest stretch during which the hand hides more than half of the cube's
visible edge length (ground truth: rays from the camera to 9 points on each of the 12 edges;
points the cube hides itself are left out; "hidden" = another geom is met first), the tracker's
own limit (``TrackerConfig.min_good_fraction`` = 0.5).

Ground truth is read here, by the experiment, never by the method.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np
import pinocchio as pin

import naograsp  # noqa: F401  (sets MUJOCO_GL for headless machines)
from naograsp.control.gains import GAIN_KINDS
from naograsp.experiment.trial import TrialSettings, run_trial
from naograsp.perception.edges import BoxModel, pose_distance
from naograsp.sim.world import GroundTruth, SimWorld

PHASES = ("pregrasp", "grasp", "hold")
DT = 0.05
_BOX = BoxModel(0.03)
_S = np.linspace(0.05, 0.95, 9)
EDGE_POINTS = np.concatenate(
    [_BOX.corners[a] + _S[:, None] * (_BOX.corners[b] - _BOX.corners[a]) for a, b in _BOX.edges]
)


def hand_occlusion(world: SimWorld) -> float:
    """Share of the cube's self-visible edge points that another geom hides from the camera."""
    gt = GroundTruth(world)
    T_c = gt.site_pose("CameraBottom_optical_frame")
    T_o = gt.cube_pose()
    P = EDGE_POINTS @ T_o[:3, :3].T + T_o[:3, 3]
    frac, gid = world.first_hits(T_c[:3, 3], P, body_exclude="Head")
    d = np.linalg.norm(P - T_c[:3, 3], axis=1)
    early = frac * d < d - 1e-3
    cube = world.model.geom("cube_geom").id
    own = early & (gid == cube)
    other = early & (gid != cube)
    return float(other[~own].sum() / max((~own).sum(), 1))


def run(settings: TrialSettings, occlusion: bool = False):
    """One trial with the truth (and the hand occlusion) recorded before every camera frame."""
    truth_at: dict[float, tuple] = {}

    def record(world: SimWorld) -> None:  # after the control period ending at world.time
        gt = GroundTruth(world)
        t = round(world.time, 3)  # = the robot clock (both start at the trial's reset)
        truth_at[t] = (gt.cube_in_camera("CameraBottom"), hand_occlusion(world) if occlusion else 0)

    n = int(settings.sim_time_budget_s / DT) + 2
    events = [(k * DT, record) for k in range(1, n)]
    out = run_trial(settings, keep_frames=False, sim_events=events)
    rows = []
    for r in out.trace.rows:
        key = round(r["t"], 3)
        if "est_cx" not in r or key not in truth_at:
            continue
        T, occ = truth_at[key]
        E = np.eye(4)
        E[:3, :3] = pin.exp3(np.array([r["est_rx"], r["est_ry"], r["est_rz"]]))
        E[:3, 3] = [r["est_cx"], r["est_cy"], r["est_cz"]]
        dt, dr = pose_distance(E, T)
        rows.append({**r, "err_mm": 1000 * dt, "err_deg": dr, "occ": occ})
    return out.record, rows


def longest(flags) -> float:
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return round(best * DT, 2)


def cmd_init(seeds: int) -> None:
    recs, per_phase = [], defaultdict(list)
    for seed in range(seeds):
        rec, rows = run(TrialSettings(method="mbt", seed=seed))
        recs.append(rec)
        for r in rows:
            if r.get("confirmed") and r["phase"] in PHASES:
                per_phase[r["phase"]].append((r["err_mm"], r["err_deg"]))
    keys = ("init_pose_error_mm", "init_pose_error_deg", "confirm_pose_error_mm")
    keys += ("confirm_pose_error_deg",)
    out = {k: round(float(np.median([r[k] for r in recs])), 2) for k in keys}
    out.update({f"{k}_p90": round(float(np.percentile([r[k] for r in recs], 90)), 2) for k in keys})
    out["outcomes"] = {
        o: sum(r["outcome"] == o for r in recs) for o in {r["outcome"] for r in recs}
    }
    for ph, e in per_phase.items():
        e = np.array(e)
        out[f"tracker_{ph}"] = {
            "frames": len(e),
            "median_mm": round(float(np.median(e[:, 0])), 2),
            "median_deg": round(float(np.median(e[:, 1])), 2),
            "p90_mm": round(float(np.percentile(e[:, 0], 90)), 2),
            "p90_deg": round(float(np.percentile(e[:, 1], 90)), 2),
        }
    print(json.dumps(out, indent=2))


def cmd_coast(seeds: int, json_path: str | None) -> None:
    from naograsp.campaign.sampling import trial_seeds

    lifted = {f"max_coast_{p}_s": 100.0 for p in PHASES}
    from naograsp.experiment.studies import table1_start
    from naograsp.paper_reference import PAPER001_RUNS_PER_STRATEGY as RUNS

    start = table1_start()  # Table I's initial conditions, as compare-gains uses them
    servo = {**start["servo"], **lifted}
    lines = []
    for i, gain in enumerate(GAIN_KINDS):
        # the seeds of naograsp compare-gains --repeats 40 (commands.compare_gains), first N
        for seed in trial_seeds(1000 * i, RUNS)[:seeds]:
            st = TrialSettings(
                method="mbt",
                gain=gain,
                realism="paper",
                seed=int(seed),
                method_config={"servo": servo, "grasp": start["grasp"]},
            )
            rec, rows = run(st, occlusion=True)
            line = {"gain": gain, "seed": int(seed), "outcome": rec["outcome"]}
            line["confirmed_at_s"] = rec.get("confirmed_at_s")
            for ph in PHASES:
                rs = [r for r in rows if r["phase"] == ph]
                if rs:
                    line[f"unconfirmed_{ph}_s"] = longest(not r["confirmed"] for r in rs)
                    line[f"hidden_half_{ph}_s"] = longest(r["occ"] > 0.5 for r in rs)
                    line[f"hidden_max_{ph}"] = round(max(r["occ"] for r in rs), 2)
            print(json.dumps(line), flush=True)
            lines.append(line)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(lines, f, indent=1)
    ok = [x for x in lines if x["outcome"] == "success"]
    for ph in PHASES:
        for key in (f"hidden_half_{ph}_s", f"unconfirmed_{ph}_s", f"hidden_max_{ph}"):
            v = [x[key] for x in ok if key in x]
            if v:
                print(f"successes: {key}: max {max(v)}, median {float(np.median(v))}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("init", "coast"))
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    if a.what == "init":
        cmd_init(a.seeds or 20)
    else:
        cmd_coast(a.seeds or 10, a.json)

"""The hand's grasp tolerance (issue 18): the scripted grasp of ``naograsp.experiment.grasp_tolerance``
over the cube's offset along the fingers x along the closing axis x the grasp point's height x the
cube's yaw to the closing axis (0-45 deg), from ground truth. Writes ``DIR/grasp_tolerance.csv``
(one row per grasp) and ``DIR/grasp_tolerance.png`` (held / not held, one panel per yaw and height)
and prints the band: per yaw, the held cells and the held range along each axis through the
nominal point.

    python bench/grasp_tolerance.py [--out results/grasp_tolerance] [--step-mm 3] [--half-mm 9]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import pandas as pd

os.environ.setdefault("MUJOCO_GL", "egl")

from naograsp.experiment.grasp_tolerance import NOMINAL_HEIGHT_M, scan  # noqa: E402
from naograsp.robot.nao_model import PINCER_GRASP_POINT  # noqa: E402

YAWS_DEG = (0.0, 15.0, 30.0, 45.0)


def _band(df: pd.DataFrame, axis: str, other: str) -> tuple[float, float] | None:
    """Held range (mm) along ``axis`` through the nominal point (other offset 0, nominal height)."""
    s = df[(df[other].abs() < 1e-9) & ((df.height_m - NOMINAL_HEIGHT_M).abs() < 1e-9)]
    held = s[s.held][axis] * 1e3
    return (float(held.min()), float(held.max())) if len(held) else None


def figure(df: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    heights = sorted(df.height_m.unique())
    yaws = sorted(df.cube_yaw_deg.unique())
    fig, axes = plt.subplots(
        len(heights), len(yaws), figsize=(3.0 * len(yaws), 2.8 * len(heights)), squeeze=False
    )
    for i, h in enumerate(heights):
        for j, y in enumerate(yaws):
            ax = axes[i][j]
            s = df[(df.height_m == h) & (df.cube_yaw_deg == y)]
            ok = s[s.held]
            no = s[~s.held]
            ax.scatter(
                no.closing_axis_m * 1e3, no.along_fingers_m * 1e3, c="#d62728", marker="x", s=28
            )
            ax.scatter(
                ok.closing_axis_m * 1e3, ok.along_fingers_m * 1e3, c="#2ca02c", marker="s", s=40
            )
            ax.axhline(0, color="0.7", lw=0.6)
            ax.axvline(0, color="0.7", lw=0.6)
            ax.set_title(
                f"yaw {y:.0f}°, grasp point {h * 1e3:.0f} mm up: {len(ok)}/{len(s)}", fontsize=9
            )
            if i == len(heights) - 1:
                ax.set_xlabel("offset along closing axis (mm, + towards fingers)", fontsize=8)
            if j == 0:
                ax.set_ylabel("offset along fingers (mm, + towards tips)", fontsize=8)
    fig.legend(
        handles=[
            Patch(color="#2ca02c", label="held 2 s after a 5 cm lift"),
            Patch(color="#d62728", label="not held"),
        ],
        loc="upper right",
    )
    gp = ", ".join(f"{v * 1e3:.0f}" for v in PINCER_GRASP_POINT)
    fig.suptitle(
        f"Scripted grasp of the 3 cm cube: cube centre offset from the grasp point ({gp}) mm in r_gripper",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="results/grasp_tolerance")
    ap.add_argument("--step-mm", type=float, default=3.0)
    ap.add_argument("--half-mm", type=float, default=9.0)
    ap.add_argument("--heights-mm", type=float, nargs="+", default=[18.0, 22.0, 26.0])
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    k = int(round(a.half_mm / a.step_mm))
    offs = np.arange(-k, k + 1) * a.step_mm / 1e3
    t0 = time.perf_counter()
    rows = [r.row() for r in scan(offs, offs, np.array(a.heights_mm) / 1e3, np.array(YAWS_DEG))]
    df = pd.DataFrame(rows)
    df.to_csv(out / "grasp_tolerance.csv", index=False, float_format="%.4f")
    figure(df, out / "grasp_tolerance.png")
    summary = {"grasp_point_m": list(PINCER_GRASP_POINT), "grasps": len(df)}
    for y in YAWS_DEG:
        s = df[df.cube_yaw_deg == y]
        summary[f"yaw_{y:.0f}"] = {
            "held": int(s.held.sum()),
            "cells": len(s),
            "along_fingers_mm": _band(s, "along_fingers_m", "closing_axis_m"),
            "closing_axis_mm": _band(s, "closing_axis_m", "along_fingers_m"),
        }
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()

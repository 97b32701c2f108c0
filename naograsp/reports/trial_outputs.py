"""One trial's files (`naograsp trial`): trial.json, trace.csv, the error plot, the annotated
frames and, if recorded, video.mp4; and the line the command prints."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from naograsp.experiment.trial import TrialOutput
from naograsp.reports.plots import plot_trial_error
from naograsp.robot.interface import CONTROL_RATE_HZ


def write_outputs(out: TrialOutput, directory: Path, fps: float = CONTROL_RATE_HZ) -> None:
    """trial.json, trace.csv, error plot, annotated frames and (optionally) video.mp4."""
    import cv2
    import pandas as pd

    directory.mkdir(parents=True, exist_ok=True)
    (directory / "trial.json").write_text(json.dumps(out.record, indent=2, default=_np_default))
    df = pd.DataFrame(out.trace.rows)
    df.to_csv(directory / "trace.csv", index=False)
    if len(df):
        plot_trial_error(df, directory / "error.png", title=_title(out.record))
    for name, img in out.frames.items():
        cv2.imwrite(str(directory / f"frame_{name}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if out.video:
        import imageio.v2 as imageio

        with imageio.get_writer(directory / "video.mp4", fps=fps, macro_block_size=8) as w:
            for f in out.video:
                w.append_data(f)


def _title(rec: dict[str, Any]) -> str:
    g = f" / {rec['gain']}" if rec.get("gain") else ""
    return f"{rec['method']}{g} at {rec['cube_xy']} — {rec.get('outcome')}"


def _np_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def trial_summary(r: dict[str, Any]) -> str:
    """One line: method, cube, seed, realism, outcome, times, convergence and any error."""
    ct = r.get("converge_time_s")
    if isinstance(ct, dict):
        ct_s = ", ".join(f"{k} {'-' if v is None else f'{v:.2f} s'}" for k, v in ct.items())
    else:
        ct_s = f"{ct:.2f} s" if ct is not None else "-"
    return (
        f"{r['method']}{'/' + r['gain'] if r.get('gain') else ''} cube {tuple(r['cube_xy'])} "
        f"seed {r['seed']} [{r['realism']}, {r['perception']}]: {r['outcome'].upper()} "
        f"in {r['sim_time_s']:.1f} s sim ({r['run_wall_s']:.1f} s wall); converge {ct_s}"
        + (f"; {r['error']}" if r.get("error") else "")
    )

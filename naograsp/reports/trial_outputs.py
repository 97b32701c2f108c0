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
    legend = overlay_legend(out.record.get("method"))
    for name, img in out.frames.items():
        img = with_legend(img, legend) if legend else img
        cv2.imwrite(str(directory / f"frame_{name}.png"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if out.video:
        import imageio.v2 as imageio

        with imageio.get_writer(directory / "video.mp4", fps=fps, macro_block_size=8) as w:
            for f in out.video:  # the legend under every frame, its height a multiple of 8
                w.append_data(with_legend(f, legend, multiple=8) if legend else f)


Legend = tuple[tuple[str, tuple[int, int, int], str], ...]
LEGEND_ROW_PX = 14  # one legend entry per row, under the frame


def overlay_legend(method: str | None) -> Legend:
    """What the marks on a method's annotated frames mean (its plugin's ``overlay_legend()``,
    naograsp.methods.registry); () when it says nothing."""
    from naograsp.methods.registry import MethodError, resolve

    try:
        hook = getattr(resolve(str(method)), "overlay_legend", None)
    except MethodError:
        return ()
    return tuple(hook()) if callable(hook) else ()


def with_legend(img: np.ndarray, legend: Legend, multiple: int = 1) -> np.ndarray:
    """The RGB frame with a dark strip under it, one row per legend entry: the mark, drawn as in
    the frame, and its meaning. ``multiple``: the whole frame's height rounded up to a multiple
    of it (a video encoder's macro blocks: no resampling)."""
    import cv2

    h, w = img.shape[:2]
    rows = LEGEND_ROW_PX * len(legend) + 4
    rows += -(h + rows) % multiple
    strip = np.full((rows, w, 3), 30, np.uint8)
    for i, (mark, color, text) in enumerate(legend):
        y = 2 + LEGEND_ROW_PX * i + LEGEND_ROW_PX // 2
        c = tuple(int(v) for v in color)
        if mark == "box":
            cv2.rectangle(strip, (4, y - 4), (16, y + 4), c, 1)
        elif mark == "dot":
            cv2.circle(strip, (10, y), 3, c, -1, cv2.LINE_AA)
        elif mark == "cross":
            cv2.drawMarker(strip, (10, y), c, cv2.MARKER_CROSS, 9, 1)
        else:
            cv2.line(strip, (4, y), (16, y), c, 2, cv2.LINE_AA)
        cv2.putText(strip, text, (22, y + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.36, (235, 235, 235), 1,
                    cv2.LINE_AA)  # fmt: skip
    return np.vstack([img, strip])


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

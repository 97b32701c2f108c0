"""Figures a reader understands without the code: a legend entry per outcome on the success map,
the arm's reach boundary where it belongs, units on every axis, the task phase on trial videos."""

import json

import numpy as np
import pandas as pd
import pytest
from matplotlib.contour import ContourSet

from naograsp.reports.plots import error_curves_figure, trial_error_figure
from naograsp.reports.success_map import (
    MIXED_STYLE,
    OUTCOME_STYLE,
    REACH_LABEL,
    REACHABLE_LABEL,
    success_map_figure,
)

FOOTPRINT = np.array([[-0.1, -0.3], [0.2, -0.3], [0.2, 0.1], [-0.1, 0.1]])
SHOULDER = (-0.19, -0.09)


def _sweep():
    rows = [
        ((0.00, -0.10), "success"),
        ((0.02, -0.12), "missed"),
        ((0.04, -0.14), "unreachable"),
        ((0.06, -0.16), "dropped"),
        ((0.01, -0.20), "lost_target"),
        ((0.03, -0.05), "success"),  # two repeats that disagree -> mixed
        ((0.03, -0.05), "missed"),
    ]
    return pd.DataFrame(
        {
            "cube_xy": [json.dumps(list(xy)) for xy, _ in rows],
            "outcome": [o for _, o in rows],
            "success": [o == "success" for _, o in rows],
        }
    )


def _ellipse_mask():
    # reachable: ((x - 0.0)/0.08)^2 + ((y + 0.1)/0.15)^2 <= 1, deliberately not symmetric in x, y
    xs = np.linspace(-0.1, 0.2, 121)
    ys = np.linspace(-0.3, 0.1, 161)
    X, Y = np.meshgrid(xs, ys)  # X[i, j] = xs[j], Y[i, j] = ys[i]: mask[i, j] at (xs[j], ys[i])
    return xs, ys, (X / 0.08) ** 2 + ((Y + 0.1) / 0.15) ** 2 <= 1.0


def _legend(fig):
    return [t.get_text() for t in fig.axes[0].get_legend().get_texts()]


def test_success_map_legend_has_one_entry_per_outcome_and_mixed():
    fig = success_map_figure(_sweep(), footprint=FOOTPRINT, region=FOOTPRINT, shoulder=SHOULDER)
    labels = _legend(fig)
    for o in ("success", "missed", "unreachable", "dropped", "lost_target"):
        assert any(lab.startswith(OUTCOME_STYLE[o]["label"]) for lab in labels), o
    assert any(lab.startswith(MIXED_STYLE["label"]) for lab in labels)
    assert "bottom camera field of view" in labels and "sampled region" in labels
    assert REACH_LABEL not in labels  # no reach given, none drawn
    # counts per entry: success drawn once (the mixed position is not a success marker)
    assert f"{OUTCOME_STYLE['success']['label']} (1)" in labels
    # unreachable and missed do not look the same
    un, mi = OUTCOME_STYLE["unreachable"], OUTCOME_STYLE["missed"]
    assert un["marker"] != mi["marker"] and un["color"] != mi["color"]
    styles = {(s["marker"], s["color"]) for s in OUTCOME_STYLE.values()}
    assert len(styles) == len(OUTCOME_STYLE)


def test_success_map_reach_contour_is_the_masks_boundary():
    xs, ys, mask = _ellipse_mask()
    fig = success_map_figure(
        _sweep(), reach=(xs, ys, mask), footprint=FOOTPRINT, region=FOOTPRINT, shoulder=SHOULDER
    )
    assert REACH_LABEL in _legend(fig) and REACHABLE_LABEL in _legend(fig)
    sets = [c for c in fig.axes[0].collections if isinstance(c, ContourSet)]
    lines = [c for c in sets if not c.filled]
    assert len(lines) == 1
    verts = np.vstack([p.vertices for p in lines[0].get_paths() if len(p.vertices)])
    # plot coordinates are (y, x): the boundary must satisfy the ellipse's equation
    y, x = verts[:, 0], verts[:, 1]
    r = np.sqrt((x / 0.08) ** 2 + ((y + 0.1) / 0.15) ** 2)
    assert len(verts) > 50
    assert np.all(np.abs(r - 1.0) < 0.05)
    # the hatched fill is the reachable side: inside the ellipse, not outside it
    (filled,) = [c for c in sets if c.filled]
    assert filled.hatches == ["//"]
    inside = np.vstack([p.vertices for p in filled.get_paths() if len(p.vertices)])
    y, x = inside[:, 0], inside[:, 1]
    assert np.all(np.sqrt((x / 0.08) ** 2 + ((y + 0.1) / 0.15) ** 2) < 1.05)
    with pytest.raises(ValueError):
        success_map_figure(
            _sweep(), reach=(xs, ys, mask.T), footprint=FOOTPRINT, region=FOOTPRINT,
            shoulder=SHOULDER,
        )  # fmt: skip


def test_success_map_title_names_the_method_and_the_realism():
    df = _sweep().assign(method="virtual-thumb", realism="paper")
    fig = success_map_figure(df, footprint=FOOTPRINT, region=FOOTPRINT, shoulder=SHOULDER)
    title = fig.axes[0].get_title()
    assert title.startswith("success map, virtual-thumb, paper realism: 2/7 (29 %)"), title
    other = success_map_figure(
        df.assign(realism="ideal"), footprint=FOOTPRINT, region=FOOTPRINT, shoulder=SHOULDER
    )
    assert "ideal realism" in other.axes[0].get_title()


def _after_grasp_trace():
    t = np.arange(0.0, 3.0, 0.05)
    phase = np.where(t < 2.0, "hold", np.where(t < 2.5, "close", "lift"))
    vis = np.where(t < 2.0, 0.3 * np.exp(-2 * t), 0.2 * (t - 2.0))  # climbs after the grasp
    return pd.DataFrame(
        {"t": t, "phase": phase, "vis_ex": -vis, "vis_ey": 0.0, "vis_norm": vis, "pre_ex": 0.0}
    ).assign(pre_ex=lambda d: d["pre_ex"].where(d["t"] < 1.0))


def test_the_visibility_error_after_the_grasp_is_marked_as_such():
    from naograsp.reports.plots import AFTER_GRASP_LABEL

    fig = trial_error_figure(_after_grasp_trace())
    vis, pre = fig.axes[0], fig.axes[1]
    spans = [p for p in vis.patches if p.get_label() == AFTER_GRASP_LABEL]
    assert len(spans) == 1
    r = spans[0]
    assert (r.get_x(), r.get_x() + r.get_width()) == pytest.approx((2.0, 2.95))  # from "close"
    assert AFTER_GRASP_LABEL in [t.get_text() for t in vis.get_legend().get_texts()]
    assert not [p for p in pre.patches if p.get_label() == AFTER_GRASP_LABEL]  # ended before


def test_the_norm_is_drawn_under_its_components():
    tr = pd.DataFrame({"t": [0.0, 0.05, 0.1], "e_u": [10.0, 5.0, 1.0], "e_v": [0.1, 0.1, 0.0]})
    tr["e_norm"] = np.hypot(tr["e_u"], tr["e_v"])  # ~ u: u used to be hidden under it
    ax = trial_error_figure(tr).axes[0]
    z = {ln.get_label(): ln.get_zorder() for ln in ax.lines}
    assert z["norm"] < z["u"] and z["norm"] < z["v"]
    widths = {ln.get_label(): ln.get_linewidth() for ln in ax.lines}
    assert widths["norm"] > widths["u"]  # visible around the component drawn over it


def test_gain_curves_have_a_title_and_labels_inside_the_figure():
    from naograsp.reports.plots import GAIN_CURVES_TITLE, gain_curves_figure

    tr = _after_grasp_trace().assign(vis_lam=0.5)
    fig = gain_curves_figure({"exponential": tr, "adaptive": tr})
    assert fig._suptitle is not None and fig._suptitle.get_text() == GAIN_CURVES_TITLE
    fig.canvas.draw()
    box = fig.bbox
    for ax in fig.axes:
        lab = ax.yaxis.label.get_window_extent()
        assert lab.x0 >= box.x0 and lab.y0 >= box.y0 and lab.y1 <= box.y1, ax.get_ylabel()
    lines = [ln for ln in fig.axes[0].lines if ln.get_linestyle() == ":"]
    assert {float(ln.get_xdata()[0]) for ln in lines if len(ln.get_xdata())} == {2.0}


def _trace(n=20):
    t = np.linspace(2.0, 3.0, n)
    return pd.DataFrame(
        {
            "t": t,
            "vis_ex": np.linspace(0.3, 0.0, n),
            "vis_ey": 0.0,
            "vis_norm": np.linspace(0.3, 0.0, n),
            "pre_ex": np.linspace(0.05, 0.0, n),
            "pre_ey": 0.0,
            "pre_ez": 0.0,
            "pre_eyaw": 0.1,  # rad
            "grasp_ex": 0.0,
            "grasp_ey": 0.0,
            "grasp_ez": np.linspace(0.05, 0.0, n),
            "grasp_eyaw": -0.05,
        }
    )


UNITS = ("(s)", "(m)", "(deg)", "(px)", "(normalised image units)")


def _assert_units(fig):
    for ax in fig.axes:
        assert ax.get_ylabel().endswith(UNITS), ax.get_ylabel()
        twin = ax.get_ylabel() == "yaw error (deg)"
        if not twin:
            assert ax.get_xlabel() == "time (s)", ax.get_title()


def test_error_curves_have_units_and_yaw_in_degrees():
    fig = error_curves_figure({"exponential": _trace(), "adaptive": _trace()})
    _assert_units(fig)
    ylabels = {ax.get_ylabel() for ax in fig.axes}
    assert {
        "image error (normalised image units)",
        "translation error (m)",
        "yaw error (deg)",
    } <= ylabels
    yaw_lines = [ln for ax in fig.axes if ax.get_ylabel() == "yaw error (deg)" for ln in ax.lines]
    values = {round(float(ln.get_ydata()[0]), 4) for ln in yaw_lines}
    assert values == {round(np.degrees(0.1), 4), round(np.degrees(-0.05), 4)}


def test_trial_error_figure_units_for_the_virtual_thumb():
    tr = pd.DataFrame({"t": [0.0, 0.05, 0.1], "e_u": [10.0, 5.0, 1.0], "e_v": [3.0, 2.0, 0.5]})
    fig = trial_error_figure(tr, "vt")
    assert [ax.get_ylabel() for ax in fig.axes] == ["image error (px)"]
    assert fig.axes[0].get_xlabel() == "time (s)"
    fig = trial_error_figure(_trace())
    _assert_units(fig)


def test_trial_video_shows_the_phase_of_the_latest_trace_row(monkeypatch):
    from naograsp.experiment import trial as trial_mod
    from naograsp.methods.base import MethodResult
    from naograsp.perception.overlay import draw_label

    # the third-person half black, so the label is all that is drawn on it
    monkeypatch.setattr(
        trial_mod, "_third_person", lambda world, shape, marks=None: np.zeros(shape, np.uint8)
    )

    class PhaseMethod:
        name = "phase-test"
        config = None

        def run(self, robot, kin, ctx):
            img = np.full((240, 320, 3), 90, np.uint8)
            for phase in ("approach", "servo", None):
                row = {"t": robot.time}
                if phase:
                    row["phase"] = phase
                ctx.trace.add(**row)
                ctx.video_frame(img)
                robot.wait_cycle()
            return MethodResult(declared_outcome="unreachable")

    out = trial_mod.run_trial(trial_mod.TrialSettings(), record_video=True, method=PhaseMethod())
    assert out.record["outcome"] == "unreachable", out.record.get("error")
    assert len(out.video) == 3
    blank = np.zeros((240, 320, 3), np.uint8)
    for frame, row in zip(out.video[:2], out.trace.rows[:2], strict=True):
        assert np.all(frame[:, :320] == 90)  # the camera half untouched
        expected = draw_label(blank, f"phase: {row['phase']}, t = {row['t']:.2f} s")
        assert np.array_equal(frame[:, 320:], expected)
    assert not np.array_equal(out.video[0][:, 320:], out.video[1][:, 320:])
    assert np.all(out.video[2][:, 320:] == 0)  # a row without a phase: no label


def test_trial_video_has_the_methods_legend_under_every_frame(tmp_path):
    """video.mp4 of an mbt trial: each frame is the recorded one with the legend strip of the
    saved frames under it (one 14 px row per mark, 4 px margin), the whole height rounded up to
    the encoder's 8 px macro blocks so that nothing is resampled."""
    import imageio.v2 as imageio

    from naograsp.experiment.trial import TrialOutput
    from naograsp.methods.base import Trace
    from naograsp.reports.trial_outputs import overlay_legend, write_outputs

    legend = overlay_legend("mbt")
    assert len(legend) >= 2
    frame = np.zeros((240, 640, 3), np.uint8)
    frame[:, :320] = (200, 60, 60)
    out = TrialOutput({"method": "mbt"}, Trace(), {}, [frame, frame])
    write_outputs(out, tmp_path)
    reader = imageio.get_reader(tmp_path / "video.mp4")
    video = [reader.get_data(i) for i in range(reader.count_frames())]
    height = -(-(240 + 14 * len(legend) + 4) // 8) * 8
    assert len(video) == 2 and video[0].shape == (height, 640, 3)
    picture, strip = video[0][:240].astype(int), video[0][240:].astype(int)
    assert np.abs(picture[8:-8, 8:312] - (200, 60, 60)).max() < 12  # (lossy codec)
    assert np.abs(strip[:, 400:] - 30).max() < 12  # the strip's dark background ...
    assert strip[:, :200].max() > 150  # ... with the marks' text on it

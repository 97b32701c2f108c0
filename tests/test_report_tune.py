"""The report's section on tuning studies (``reports.tune_section``) on hand-made study files:
its verdicts follow the validation's interval and counts, and the latency caveat appears exactly
when the tuned near-goal rate passes 0.25/dt (one frame of delay: z^2 - z + λ dt has real roots
only for λ dt <= 1/4)."""

from __future__ import annotations

import json

from naograsp.reports.tune_section import tune_section


def _study(root, name, task, strategy, gains, ci_s, lost=(0, 0), broken=None):
    d = root / "tune" / name
    d.mkdir(parents=True)
    arm = {
        "n": 40, "mean_convergence_time_s": 1.5, "n_converged": 40, "n_lost_target": lost[0],
        "n_unconfirmed_clear_view": 0,
    }  # fmt: skip
    table1 = {**arm, "mean_convergence_time_s": 12.0, "n_lost_target": lost[1]}
    summary = {
        "task": task, "strategy": strategy, "realism": "paper", "n_complete": 100,
        "best_feasible": broken is None, "best_gains": gains, "task_scale": {"rate_max": 20.0},
        "best_constraints": broken or {"lost_target": 0}, "tuning_seeds": [1, 2, 3, 4, 5],
    }  # fmt: skip
    validation = {
        "seeds": list(range(40)), "tuned": arm, "table1": table1,
        "improvement_s": sum(ci_s) / 2, "improvement_s_ci95": list(ci_s),
        "improvement_rel": 0.875, "improvement_rel_ci95": [0.85, 0.9],
        "ci_method": "paired percentile bootstrap",
    }  # fmt: skip
    (d / "summary.json").write_text(json.dumps(summary))
    (d / "validation.json").write_text(json.dumps(validation))


def test_verdicts_follow_the_interval_and_the_lost_runs(tmp_path):
    fast = {"gain_at_zero": 17.0, "gain_at_inf": 0.1, "slope_at_zero": 60.0}  # 17 x 0.05 = 0.85
    slow = {"lam0": 0.2, "lam1": 4.0, "e_lim": 0.05}  # 4 x 0.05 = 0.2 <= 0.25
    _study(tmp_path, "visibility-adaptive", "visibility", "adaptive", fast, (10.0, 11.0))
    _study(tmp_path, "grasp-switching", "grasp", "switching", slow, (-0.2, 0.3), lost=(2, 1))
    lines, snippet = tune_section(tmp_path)
    text = "\n".join(lines)
    vis = next(ln for ln in lines if ln.startswith("- visibility-adaptive"))
    grasp = next(ln for ln in lines if ln.startswith("- grasp-switching"))
    assert "faster than Table I's" in vis and "no validation run lost the cube" in vis
    assert (
        "not significant" in grasp and "2 of 40 validation runs lost the cube, more than" in grasp
    )
    assert lines.index(vis) < lines.index(grasp)  # Table II's task order
    assert "λ(0) = 17" in text and "λ1 = 4" in text
    caveat = [ln for ln in lines if "0.25/dt" in ln]
    assert len(caveat) == 1 and "visibility-adaptive" in caveat[0]
    assert "grasp-switching" not in caveat[0]
    assert any("faster than Table I's" in ln for ln in snippet)
    assert "5 tuning seeds" in vis and "no candidate met" not in vis


def test_an_infeasible_study_says_which_constraint_its_best_broke(tmp_path):
    gains = {"lam0": 0.2, "lam1": 1.0, "e_lim": 0.05}
    broken = {"lost_target": 0, "not_converged": 3.0, "sim_errors": 0}
    _study(tmp_path, "grasp-switching", "grasp", "switching", gains, (0.5, 1.0), broken=broken)
    lines, _ = tune_section(tmp_path)
    verdict = next(ln for ln in lines if ln.startswith("- grasp-switching"))
    assert "no candidate met every constraint" in verdict and "broke not_converged" in verdict
    assert "lost_target" not in verdict.split("broke")[1]
    assert "(no feasible trial)" in "\n".join(lines)


def test_no_studies_no_section(tmp_path):
    assert tune_section(tmp_path) == ([], [])
    (tmp_path / "tune" / "half-done").mkdir(parents=True)  # a study still running: no files
    assert tune_section(tmp_path) == ([], [])

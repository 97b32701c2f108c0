"""configs/mbt.toml: Table I values as printed, and theory improvements close to Table II."""

import math
import tomllib

import pytest

from naograsp.control import continuous_convergence_time, switching_time_ratio
from naograsp.methods.mbt.config import gain_from_task_config
from naograsp.paths import CONFIGS_DIR
from naograsp.sim.sim_robot import CONTROL_PERIOD_S

CFG = tomllib.loads((CONFIGS_DIR / "mbt.toml").read_text())
TASKS = CFG["tasks"]

# Table I of the paper (e_inf, e_lim in m; visibility λ deliberately not checked, see the config)
TABLE_I = {
    "visibility": {"e0": 0.3, "e_inf": 0.005, "e_lim": 0.05},
    "pregrasp": {"e0_m": 0.25, "e0_deg": 180.0, "e_inf_m": 0.005, "e_inf_deg": 15.0,
                 "e_lim_m": 0.05, "lam0": 1.2},
    "grasp": {"e0_m": 0.005, "e0_deg": 15.0, "e_inf_m": 0.001, "e_inf_deg": 3.0,
              "e_lim_m": 0.005, "lam0": 1.2},
}  # fmt: skip
# Table II improvements over case (4): (case 5, case 7)
TABLE_II = {"visibility": (0.401, 0.554), "pregrasp": (0.504, 0.415), "grasp": (0.48, 0.526)}


def _norms(task):
    if "e0" in task:
        return task["e0"], task["e_inf"], task["e_lim"]
    return task["e0_m"], task["e_inf_m"], task["e_lim_m"]


@pytest.mark.parametrize("name", TABLE_I)
def test_table_i_values(name):
    for key, value in TABLE_I[name].items():
        assert TASKS[name][key] == value
    assert TASKS[name]["lam"] == TASKS[name]["lam0"]
    assert TASKS[name]["lam1"] > TASKS[name]["lam0"]
    assert CONTROL_PERIOD_S == 0.05  # the papers' 20 Hz control rate


def test_visibility_lambda_reproduces_table_ii_exponential_time():
    task = TASKS["visibility"]
    t = continuous_convergence_time(gain_from_task_config("exponential", task), 0.3, 0.005)
    assert t == pytest.approx(26.3, abs=0.3)  # Table II case (4)


def test_visibility_switching_is_the_papers_45_percent():
    task = TASKS["visibility"]
    e0, e_inf, e_lim = _norms(task)
    r = switching_time_ratio(task["lam0"], task["lam1"], e0, e_lim, e_inf)
    assert 1 - r == pytest.approx(0.45, abs=0.005)


@pytest.mark.parametrize("name", TABLE_I)
def test_theoretical_improvements_close_to_table_ii(name):
    task = TASKS[name]
    e0, e_inf, _ = _norms(task)
    t = {k: continuous_convergence_time(gain_from_task_config(k, task), e0, e_inf)
         for k in ("exponential", "switching", "adaptive")}  # fmt: skip
    switching, adaptive = (1 - t[k] / t["exponential"] for k in ("switching", "adaptive"))
    assert switching == pytest.approx(TABLE_II[name][0], abs=0.05)
    assert adaptive == pytest.approx(TABLE_II[name][1], abs=0.01)


@pytest.mark.parametrize("name", TABLE_I)
def test_gains_are_stable_at_20_hz(name):
    task = TASKS[name]
    dt = CONTROL_PERIOD_S
    peak = max(task["lam1"], task["lam0"] + task["adaptive_a"])
    assert peak * dt < 1.0  # monotone Euler step
    assert math.isfinite(peak)

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import pytest  # noqa: E402

# naograsp loads LibQi (qi) before anything loads Pinocchio's collision library: loaded after it,
# a failed qi connect is never reported and closing that session hangs (naograsp/__init__.py).
# Test modules import pinocchio at their top, so the package is imported here, before them.
import naograsp  # noqa: E402, F401


@pytest.fixture(scope="session")
def world():
    from naograsp.sim.world import SimWorld

    return SimWorld()


@pytest.fixture(scope="session")
def kin():
    from naograsp.kinematics.model import NaoKinematics

    return NaoKinematics()


# The default run's longest tests (issue 22: the default set in <= 150 s on 2 cores; CI runs the
# slow set too, `.ci/run`): real-time NAOqi trials, campaign-engine fault and Dask cases, a
# kernel compile without a cache, and a few closed-loop trials, each >= 4 s on this machine
# (`python -m pytest --durations=60`). Marked slow here, in one place, by node id.
_SLOW = {
    "tests/test_naoqi_trial.py::test_virtual_thumb_on_the_served_robot",
    "tests/test_naoqi_trial.py::test_mbt_with_the_automatic_initialiser_on_the_served_robot",
    "tests/test_naoqi_trial.py::test_sigterm_mid_trial_holds_the_arm_unsubscribes_and_records",
    "tests/test_naoqi_trial.py::test_server_killed_mid_trial",
    "tests/test_naoqi_trial.py::test_mbt_without_clicks_or_auto_exits_2_before_moving",
    "tests/test_naoqi_server.py::test_bad_options_exit_2",
    "tests/test_naoqi_server.py::test_real_time_and_clean_stop",
    "tests/test_naoqi_server.py::test_sigterm_logs_the_truth_and_exits_0",
    "tests/test_naoqi_server.py::test_listens_on_loopback_and_says_where",
    "tests/test_campaign_engine.py::test_same_rows_serial_pool_and_dask",
    "tests/test_campaign_engine.py::test_worker_crash_is_isolated_in_the_pool",
    "tests/test_campaign_pool.py::test_campaigns_in_one_block_share_the_workers",
    "tests/test_campaign_pool.py::test_a_side_task_that_kills_its_worker_runs_here_and_the_campaign_goes_on",
    "tests/test_campaign_resume.py::test_resume_after_sigkill",
    "tests/test_campaign_faults.py::test_sigkill_of_a_sweep_leaves_no_orphan[pool]",
    "tests/test_edge_compiled.py::test_kernels_compile_without_a_writable_cache",
    "tests/test_edge_compiled.py::test_search_kernel_is_the_numpy_search",
    "tests/test_mbt_closed_loop.py::test_oracle_visibility_switching_ratio_matches_eq6",
    "tests/test_blob.py::test_roi_detection_equals_full_image_detection_on_rendered_trials",
    "tests/test_cli_bad_input.py::test_dead_scheduler_is_exit_2_within_10_s_and_leaves_nothing",
    "tests/test_auto_init.py::test_mbt_trial_with_the_automatic_initialiser_is_scored_against_the_start_truth",
}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid in _SLOW:
            item.add_marker(pytest.mark.slow)

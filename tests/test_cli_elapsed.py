"""The end-to-end time and throughput line of the campaign commands."""

import re
import time

from naograsp.cli.app import elapsed_line


def test_throughput_is_trials_over_the_elapsed_time():
    line = elapsed_line(time.perf_counter() - 4.0, 8, 2, resumed=False)
    s = float(re.search(r"([\d.]+) s end to end", line).group(1))
    rate = float(re.search(r"([\d.]+) trials/s", line).group(1))
    assert 4.0 <= s < 5.0 and "2 workers" in line and "8 trials" in line
    assert abs(rate - 8 / s) <= 0.006  # printed to 2 decimals


def test_a_resumed_campaign_reports_no_rate():
    line = elapsed_line(time.perf_counter() - 1.0, 8, 1, resumed=True)
    assert "trials/s" not in line and "1 worker" in line and "workers" not in line

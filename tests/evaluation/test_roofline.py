"""The in-flight benchmark's roofline: the smaller of N/L and cores/c, and the fraction of it."""

import pytest

from vlmnav_app.bench.roofline import roofline


def test_issue_30s_measured_run_is_cpu_bound():
    # 65 episodes x 10 steps, 1.0 s model, 33.8 s of CPU on 2 cores, 650 steps in 28.4 s.
    line = roofline(65, 1.0, 33.8, 650, 650 / 28.4, cores=2)
    assert line.cpu_ms_per_step == pytest.approx(52.0)
    assert line.latency_bound == 65 and line.cpu_bound == pytest.approx(2 / 0.052)
    assert line.bound_by == "cpu" and line.bound == pytest.approx(38.46, abs=0.01)
    assert line.fraction == pytest.approx((650 / 28.4) / (2 / 0.052))


def test_few_episodes_in_flight_are_latency_bound():
    line = roofline(4, 2.0, 1.0, 100, 1.9, cores=2)  # 10 ms a step: 200 steps/s of CPU, 2 of latency
    assert line.bound_by == "latency" and line.bound == 2.0 and line.fraction == pytest.approx(0.95)
    row = line.as_row()
    assert row["fraction_of_roofline"] == 0.95 and row["cores"] == 2 and row["bound_by"] == "latency"


def test_no_steps_give_no_cpu_bound_and_a_zero_fraction():
    line = roofline(8, 1.0, 5.0, 0, 0.0, cores=2)
    assert line.cpu_bound == 0.0 and line.fraction == 0.0


def test_the_default_cores_are_the_ones_this_process_may_use():
    import os

    assert roofline(1, 1.0, 1.0, 10, 1.0).cores == len(os.sched_getaffinity(0))

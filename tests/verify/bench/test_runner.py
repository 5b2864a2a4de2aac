"""verify.bench.runner.benchmark returns the figures maglev-ftc bench prints: each is checked against
the others it is computed from (no timing asserted: the machine's speed is not under test)."""

import math

import pytest

from studies.runner import resolve_n_jobs
from verify.bench.runner import benchmark


def test_one_repeat_the_figures_follow_from_the_timings():
    """With one pair per figure, each ratio is that pair's ratio and each rate the work over
    its time: a figure reported from the wrong timing, or a swapped ratio, fails here."""
    b = benchmark(n_samples=8, t_end=0.5, repeats=1)
    assert (b["n_samples"], b["t_end_s"], b["repeats"]) == (8, 0.5, 1)
    assert b["cores"] == resolve_n_jobs(None)
    assert b["kernel_s"] > 0 and b["runner_s"] > 0 and b["runner_1job_s"] > 0
    work = b["n_samples"] * b["t_end_s"]   # trajectory-seconds
    assert b["kernel_traj_s_per_s"] == pytest.approx(work / b["kernel_s"], rel=1e-12)
    assert b["runner_traj_s_per_s"] == pytest.approx(work / b["runner_s"], rel=1e-12)
    assert b["throughput_ratio"] == pytest.approx(b["kernel_s"] / b["runner_s"], rel=1e-12)
    assert b["throughput_pairs_min_max"] == [b["throughput_ratio"]] * 2
    # CPU time is counted in clock ticks (10 ms): a run this short may read none, and the
    # benchmark then says nan rather than dividing by zero (a cold CI runner met it)
    if b["runner_cpu_s"] > 0:
        assert b["cpu_efficiency"] == pytest.approx(b["kernel_cpu_s"] / b["runner_cpu_s"], rel=1e-12)
    else:
        assert b["runner_cpu_s"] == 0 and math.isnan(b["cpu_efficiency"])
    if b["cores"] >= 2:
        assert b["scaling_2_over_1"] == pytest.approx(b["runner_1job_s"] / b["runner_2job_s"], rel=1e-12)
        assert b["scaling_pairs_min_max"] == [b["scaling_2_over_1"]] * 2
        assert b["kernel_scaling_2_over_1"] == pytest.approx(b["kernel_1thread_s"] / b["kernel_2thread_s"], rel=1e-12)
        assert b["scaling_vs_kernel"] == pytest.approx(b["scaling_2_over_1"] / b["kernel_scaling_2_over_1"], rel=1e-12)
    else:
        assert math.isnan(b["scaling_2_over_1"]) and b["scaling_pairs_min_max"] is None
        assert math.isnan(b["kernel_scaling_2_over_1"]) and math.isnan(b["scaling_vs_kernel"])
    # the goals are issue 6's, stated with the figures they judge
    assert (b["throughput_goal"], b["scaling_goal"]) == (0.8, 1.8)


def test_benchmark_takes_the_median_of_interleaved_pairs_and_reports_their_range():
    b = benchmark(n_samples=4, t_end=0.2, repeats=3)
    assert b["repeats"] == 3
    lo, hi = b["throughput_pairs_min_max"]
    assert 0 < lo <= b["throughput_ratio"] <= hi
    if b["cores"] >= 2:
        lo, hi = b["scaling_pairs_min_max"]
        assert 0 < lo <= b["scaling_2_over_1"] <= hi
    # the rate is the work over the median time, not over one of the three
    assert b["kernel_traj_s_per_s"] == pytest.approx(4 * 0.2 / b["kernel_s"], rel=1e-12)
    with pytest.raises(ValueError, match="repeats >= 1"):
        benchmark(n_samples=4, t_end=0.2, repeats=0)

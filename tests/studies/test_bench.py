"""studies.runner.benchmark returns the figures maglev-ftc bench prints (no timing asserted)."""

import pytest

from studies.runner import benchmark


def test_benchmark_reports_ratio_and_scaling():
    b = benchmark(n_samples=8, t_end=0.5)
    assert b["n_samples"] == 8 and b["t_end_s"] == 0.5
    for key in ("kernel_s", "runner_s", "throughput_ratio", "runner_1job_s", "runner_2job_s", "scaling_2_over_1"):
        assert key in b
    assert b["throughput_goal"] == 0.8 and b["scaling_goal"] == 1.8
    assert b["kernel_s"] > 0 and b["runner_s"] > 0


def test_benchmark_takes_the_median_of_interleaved_pairs_and_reports_their_range():
    b = benchmark(n_samples=4, t_end=0.2, repeats=3)
    assert b["repeats"] == 3
    lo, hi = b["scaling_pairs_min_max"]
    assert lo <= b["scaling_2_over_1"] <= hi
    lo, hi = b["throughput_pairs_min_max"]
    assert lo <= b["throughput_ratio"] <= hi
    with pytest.raises(ValueError, match="repeats >= 1"):
        benchmark(n_samples=4, t_end=0.2, repeats=0)

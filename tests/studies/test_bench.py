"""studies.runner.benchmark returns the figures maglev-ftc bench prints (no timing asserted)."""

from studies.runner import benchmark


def test_benchmark_reports_ratio_and_scaling():
    b = benchmark(n_samples=8, t_end=0.5)
    assert b["n_samples"] == 8 and b["t_end_s"] == 0.5
    for key in ("kernel_s", "runner_s", "throughput_ratio", "runner_1job_s", "runner_2job_s", "scaling_2_over_1"):
        assert key in b
    assert b["throughput_goal"] == 0.8 and b["scaling_goal"] == 1.8
    assert b["kernel_s"] > 0 and b["runner_s"] > 0

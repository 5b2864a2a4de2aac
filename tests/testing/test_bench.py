"""The overhead measurement maglev-ftc bench reports: its bookkeeping, not its timings."""

import math

from verify.testing._bench import GOAL_RATIO, measure_overhead


def test_measure_overhead_times_the_same_examples_both_ways():
    r = measure_overhead(n_examples=3, t_end=20.0, repeats=1)
    assert r["n_examples"] == 3 and r["examples_passed"] == 3 - r["examples_rejected"]
    assert r["kernel_calls"] == r["examples_run"] + r["longer_reruns"] >= 3
    for key in ("property_s", "kernel_s", "simulate_s", "hypothesis_s", "ratio_to_kernel", "ratio_to_simulate"):
        assert math.isfinite(r[key]) and r[key] > 0, key
    assert r["goal_ratio"] == GOAL_RATIO and r["goal_met"] == (r["ratio_to_kernel"] <= GOAL_RATIO)


def test_a_shorter_horizon_is_applied_to_the_drawn_scenarios():
    r = measure_overhead(n_examples=2, t_end=12.0, repeats=1, space="global")
    assert r["t_end_s"] == 12.0 and r["space"] == "global"

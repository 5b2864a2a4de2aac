"""The overhead measurement maglev-ftc bench reports: its bookkeeping, not its timings."""

import math

from verify.bench.report import headline
from verify.bench.testing_overhead import GOAL_RATIO, measure_overhead


def test_measure_overhead_times_the_same_examples_both_ways():
    r = measure_overhead(n_examples=3, t_end=20.0, repeats=1)
    assert r["n_examples"] == 3 and r["examples_passed"] == 3 - r["examples_rejected"]
    assert r["kernel_calls"] == r["examples_run"] + r["longer_reruns"] >= 3
    for key in ("property_s", "kernel_s", "simulate_s", "hypothesis_s", "ratio_to_kernel", "ratio_to_simulate"):
        assert math.isfinite(r[key]) and r[key] > 0, key
    assert r["goal_ratio"] == GOAL_RATIO and r["goal_met"] == (r["ratio_to_kernel"] <= GOAL_RATIO)
    assert r["hypothesis_floor_ratio"] > 1.0  # hypothesis costs something on top of the kernel


def test_the_bench_table_shows_the_goal_and_its_floor():
    """bench.md once lost this row: headline() looked for a key measure_overhead never wrote."""
    r = measure_overhead(n_examples=2, t_end=20.0, repeats=1)
    rows = {row["what"]: row for row in headline({"testing": r})}
    goal = next(row for w, row in rows.items() if w.startswith("downstream property test"))
    assert goal["measured"] == r["ratio_to_kernel"] and goal["goal"] == f"<= {GOAL_RATIO:g}"
    assert goal["met"] == (r["ratio_to_kernel"] <= GOAL_RATIO)
    floor = next(row for w, row in rows.items() if "the floor" in w)
    assert floor["measured"] == r["hypothesis_floor_ratio"]


def test_a_shorter_horizon_is_applied_to_the_drawn_scenarios():
    r = measure_overhead(n_examples=2, t_end=12.0, repeats=1, space="global")
    assert r["t_end_s"] == 12.0 and r["space"] == "global"

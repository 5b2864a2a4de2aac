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


def test_the_examples_do_not_depend_on_the_modules_loaded(tmp_path, monkeypatch):
    """hypothesis >= 6.131 draws some values from the literals of the local modules loaded: the
    bench drew other examples than a script calling the same function (25 examples taking 0.59 s
    against 27 taking 2.7 s). A module with new literals loaded between two measurements must not
    change the examples."""
    import importlib
    import sys

    from hypothesis.internal.conjecture import providers

    before = measure_overhead(n_examples=6, t_end=20.0, repeats=1)
    assert before["source_constants"] is False  # the pool was emptied, not merely left alone
    mod = tmp_path / "bench_literals_probe.py"
    mod.write_text("LITERALS = [" + ", ".join(f"{0.123456 + k * 0.0371:.6f}" for k in range(400)) + "]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.import_module("bench_literals_probe")
    try:
        # the module is one hypothesis would draw from, were the pool not emptied
        assert any(abs(c - 0.123456) < 1e-12 for c in providers._get_local_constants().floats)
        after = measure_overhead(n_examples=6, t_end=20.0, repeats=1)
    finally:
        sys.modules.pop("bench_literals_probe", None)
    assert after["examples_digest"] == before["examples_digest"]
    assert after["examples_run"] == before["examples_run"]

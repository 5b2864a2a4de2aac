"""The bench's host probe (verify.bench.harness.host_speed): a fixed compiled loop, timed at the
bench's start and end, so that the absolute times can be read against the machine's speed."""

import math

from verify.bench import harness
from verify.bench.report import headline


def test_the_probe_times_the_whole_loop_per_iteration(monkeypatch):
    """ns per iteration is the loop's wall time over its iterations: a loop of twice the
    iterations reads about the same per iteration (not twice), and the fields are consistent."""
    r = harness.host_speed(repeats=3)
    assert r["iterations"] == harness.HOST_ITERATIONS and r["repeats"] == 3
    assert 0.0 < r["fastest"] <= r["ns_per_iteration"] <= r["slowest"] and math.isfinite(r["slowest"])
    monkeypatch.setattr(harness, "HOST_ITERATIONS", 2 * harness.HOST_ITERATIONS)
    r2 = harness.host_speed(repeats=3)
    # generous: the shared machine's noise, against the factor 2 a per-call time would show
    assert 0.5 < r2["ns_per_iteration"] / r["ns_per_iteration"] < 1.6


def test_the_loop_is_the_logistic_maps_it_says():
    a, b, c, d = 0.1, 0.2, 0.3, 0.4
    for _ in range(5):
        a, b, c, d = 3.9 * a * (1 - a), 3.8 * b * (1 - b), 3.7 * c * (1 - c), 3.6 * d * (1 - d)
    assert harness._host_loop(5) == a + b + c + d


def test_the_table_has_the_host_row_when_both_ends_were_measured():
    doc = {"host_start": {"ns_per_iteration": 2.5}, "host_end": {"ns_per_iteration": 4.93}}
    row = next(r for r in headline(doc) if r["what"].startswith("host speed"))
    assert row["measured"] == "2.5 / 4.93 ns" and row["goal"] is None
    assert not [r for r in headline({"host_start": doc["host_start"]}) if r["what"].startswith("host speed")]

"""The bench's host probe (verify.bench.harness.host_speed): a dependent chain of loads, read
before and after every section, so that the absolute times can be read against the machine's
speed of the moment."""

import math

import numpy as np

from verify.bench import harness
from verify.bench.report import headline


def test_the_probe_times_the_whole_chain_per_load(monkeypatch):
    """ns per load is the chain's wall time over its steps: twice the steps read about the same
    per load (not twice), and the fields are consistent."""
    r = harness.host_speed(repeats=3)
    assert r["steps"] == harness.HOST_STEPS and r["repeats"] == 3
    assert 0.0 < r["fastest"] <= r["ns_per_load"] <= r["slowest"] and math.isfinite(r["slowest"])
    monkeypatch.setattr(harness, "HOST_STEPS", 2 * harness.HOST_STEPS)
    r2 = harness.host_speed(repeats=3)
    # generous: the shared machine's noise, against the factor 2 a per-call time would show
    assert 0.5 < r2["ns_per_load"] / r["ns_per_load"] < 1.6


def test_the_ring_is_one_cycle_through_every_entry():
    """A ring of shorter cycles would keep the chain in a few cache lines and time nothing."""
    harness.host_speed(repeats=1)
    ring = harness._HOST["ring"]
    seen, j = set(), 0
    for _ in range(len(ring)):
        seen.add(j)
        j = int(ring[j])
    assert j == 0 and len(seen) == len(ring) == harness.HOST_RING
    assert harness._host_chain(ring, len(ring)) == 0 and harness._host_chain(ring, 1) == ring[0]
    assert ring.nbytes == 32 * 1024 and np.unique(ring).size == len(ring)


def test_the_table_has_the_host_row_with_its_readings():
    doc = {"host": {"readings_ns": [2.5, 3.9, 2.6], "median_ns": 2.6}}
    row = next(r for r in headline(doc) if r["what"].startswith("host speed"))
    assert row["measured"] == "2.6 ns, 2.5 - 3.9" and row["goal"] is None and "3 readings" in row["what"]
    assert not [r for r in headline({}) if r["what"].startswith("host speed")]

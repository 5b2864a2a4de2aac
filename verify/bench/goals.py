"""What ``maglev-ftc bench`` measures (its sections, in run order) and what it aims for.

Each goal is judged in the headline (:mod:`verify.bench.report`) against a figure measured in
the same run; none is asserted in tests (the machine's speed is not under test).
"""

from __future__ import annotations

__all__ = ["SECTIONS", "GOALS"]

#: The sections, in the order a full run measures them (``--only`` selects some).
SECTIONS = ("compile", "single", "batch", "memory", "transients", "agreement", "external-law", "testing", "runner",
            "lmi", "stl", "levers")

#: The goals, by the figure each judges (units in the figure's name; ratios are dimensionless).
GOALS = {
    "first_simulate_s": 60.0,           # a fresh installation's first `simulate`, caches empty
    "law_compile_s": 10.0,              # a new law's first run (its unit), the core cached
    "verify_quick_s": 60.0,             # `maglev-ftc verify` (quick), caches warm
    "verify_quick_cold_s": 120.0,       # the same with empty caches
    "single_vs_numbalsoda": 1.0,        # numbalsoda time / kernel time, same accuracy (moonshot: 2)
    "batch_vs_numbalsoda": 1.0,         # kernel rate / numbalsoda's compiled loop, at 1e-9 m
    "single_vs_solve_ivp": 100.0,       # fastest solve_ivp time / kernel time
    "batch_traj_s_per_s": 20000.0,      # default tolerances, all cores
    "batch_vs_diffrax": 1.0,            # kernel rate / diffrax vmap rate
    "batch_scaling": 1.8,               # all threads / 1 thread
    "peak_rss_mb_10000": 500.0,
    "agreement_status_pct": 100.0,
    "agreement_class_pct": 100.0,
    "external_law_ratio": 0.9,
    "testing_overhead_ratio": 1.2,
    "runner_vs_kernel": 0.8,
    "runner_scaling": 1.8,
    "stl_monitor_throughput_ratio": 0.9,  # with the claims' monitors / without, accepted points
    "deep_profile_s": 900.0,            # `verify --profile deep`, its own wall time (the committed run)
}


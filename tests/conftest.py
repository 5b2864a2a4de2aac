"""Shared test configuration: hypothesis profiles.

``ci`` (the default): derandomized, so a CI run is reproducible, and small enough for the whole
suite to stay within a few minutes on two cores, and without hypothesis's explain phase, as the
testing API's own ``ci`` profile (verify/testing/_profiles.py): it re-runs a failing example some
hundreds of times to mark the arguments that did not matter, which changes neither the example
found nor the shrunk one, and was most of the time of every test that expects a failure (the
``find`` shrink tests: 13 s -> 0.6 s, 8 s -> 0.4 s, 6 s -> 0.6 s). ``thorough``: many more examples, random, for
deep runs: ``HYPOTHESIS_PROFILE=thorough pytest -m "slow or not slow"``.
"""

import os

from hypothesis import HealthCheck, Phase, settings

# pytester runs pytest sessions inside a test: tests/testing drives maglev-ftc's own plugin with it.
pytest_plugins = ["pytester"]

settings.register_profile(
    "ci", max_examples=25, derandomize=True, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow], phases=tuple(p for p in Phase if p != Phase.explain))
settings.register_profile(
    "thorough", max_examples=1000, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


#: The default run's longest tests (seconds of one worker, measured on 2 cores), started first.
#: ``--dist loadgroup`` (pyproject.toml) hands out the groups first, largest first (the only one:
#: tests/maglev/test_integrate.py, which compiles its own integrator), then one test at a time in
#: collection order to whichever worker has fewer than three waiting; one of these begun last
#: would keep one core busy while the other waits. The first of them compiles the core's ``run``
#: when the caches are empty, while the other worker compiles the group's integrator. Each needs
#: nothing a module neighbour computes (their module fixtures serve them alone), so moving it
#: splits no shared work across the workers. A name that no longer matches fails
#: tests/test_longest_first.py.
LONGEST_FIRST = (
    "tests/verify/test_agreement.py::test_the_kernel_agrees_with_the_oracle_everywhere_sampled",  # ~45, 2 processes
    "tests/verify/test_claims_ahead.py::test_rows_ahead_are_the_parents_rows",  # ~20
    "tests/maglev/test_laws.py::test_verify_runs_the_claims_that_apply_and_names_the_skipped_ones",  # ~17
    "tests/studies/test_processes.py::test_two_runs_started_together_into_one_out_never_both_write",  # ~14
    "tests/verify/test_reproduce.py::test_cli_writes_the_table",  # ~14
    "tests/verify/test_cli_outputs.py::test_another_long_factor_is_a_partial_report_that_says_so",  # ~14
    "tests/test_docs.py::test_shell_example_runs[docs/core.md:7]",  # ~12
    "tests/test_docs.py::test_shell_example_runs[docs/studies.md:13]",  # ~12
    "tests/testing/test_excitation.py::test_the_documented_property_test_fails_for_a_law_with_kp_10",  # ~10
    "tests/verify/test_stl.py::test_compiled_robustness_is_rtamts_at_the_accepted_points[theorem]",  # ~9
    "tests/verify/test_reproduce_calibrate.py::test_tiny_grid_end_to_end",  # ~9
    "tests/test_machine_faults.py::test_sigterm_stops_a_study_like_ctrl_c_and_says_what_it_kept",  # ~8
)


def pytest_collection_modifyitems(config, items):
    rank = {nodeid: i for i, nodeid in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid, len(rank)))  # stable: the rest keep their order

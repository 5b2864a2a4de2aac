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

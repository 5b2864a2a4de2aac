"""Shared test configuration: hypothesis profiles.

``ci`` (the default): derandomized, so a CI run is reproducible, and small enough for the whole
suite to stay within a few minutes on two cores. ``thorough``: many more examples, random, for
deep runs: ``HYPOTHESIS_PROFILE=thorough pytest -m "slow or not slow"``.
"""

import os

from hypothesis import HealthCheck, settings

# pytester runs pytest sessions inside a test: tests/testing drives maglev-ftc's own plugin with it.
pytest_plugins = ["pytester"]

settings.register_profile(
    "ci", max_examples=25, derandomize=True, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.register_profile(
    "thorough", max_examples=1000, deadline=None, print_blob=True,
    suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

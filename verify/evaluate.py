"""Batch evaluation of scenarios: the one place verify/ runs many simulations.

Large batches go through the study runner (``studies.runner.evaluate``: joblib workers, Dask
when configured), small ones through the core's ``maglev.simulate.simulate_batch`` (threads).
Both give, per scenario, the flat metric dict of :func:`maglev.simulate.flat_metrics`, or
``{"status": "error", "error": ...}`` for a scenario the core refuses.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

from maglev.params import Scenario

#: Below this many scenarios the joblib workers' start-up costs more than it saves.
MIN_FOR_RUNNER = 200


def _runner():
    if os.environ.get("MAGLEV_VERIFY_NO_RUNNER"):
        return None
    from studies.runner import evaluate as runner_evaluate

    return runner_evaluate


def evaluate(scenarios: Sequence[Scenario], n_jobs: int | None = None) -> list[dict[str, Any]]:
    """Flat metric dicts of every scenario, in input order."""
    from maglev import progress

    scenarios = list(scenarios)
    if not scenarios:
        return []
    runner = _runner()
    progress.say(f"verify: a batch of {len(scenarios)} simulations")
    if runner is not None and len(scenarios) >= MIN_FOR_RUNNER:
        # The runner's bar (rate, ETA, per chunk), on a terminal only (maglev.progress).
        return list(runner(scenarios, n_jobs=n_jobs, progress=True))
    from maglev.simulate import simulate_batch

    with progress.bar(len(scenarios), "simulate", unit="sim", leave=False) as bar:
        out = simulate_batch(scenarios, n_threads=n_jobs)
        bar.update(len(out))
    return out


def engine() -> str:
    """Which engine :func:`evaluate` uses for large batches (for the report)."""
    return "studies.runner.evaluate" if _runner() is not None else "maglev.simulate.simulate_batch"

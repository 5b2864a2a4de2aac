"""Batch evaluation of scenarios: the one place verify/ runs many simulations.

Large batches go through the study runner (``studies.runner``: joblib workers, Dask when
configured), small ones through the core's ``maglev.simulate.simulate_batch`` (threads).
Both give, per scenario, the flat metric dict of :func:`maglev.simulate.flat_metrics`, or
``{"status": "error", "error": ...}`` for a scenario the core refuses; with ``monitors``
(:class:`verify.stl.Monitors`) each dict also holds the robustness of their formulas
(``rho:<name>``), computed by the kernel while it integrates.
"""

from __future__ import annotations

import os
import sys
from typing import Any, Sequence

import maglev.simulate  # noqa: F401 - bound below as the module
from maglev import progress
from maglev.asymptotic import classify_scenario
from maglev.params import Scenario

#: The core module itself (the package attribute ``maglev.simulate`` is the function), called
#: through at call time so that a substitute set on it (the tripwires of
#: tests/test_hostile_outputs.py) is the one used, as in :mod:`studies.runner`.
_CORE = sys.modules["maglev.simulate"]

#: Below this many scenarios the joblib workers' start-up costs more than it saves.
MIN_FOR_RUNNER = 200


def _runner():
    if os.environ.get("MAGLEV_VERIFY_NO_RUNNER"):
        return None
    from studies import runner  # on use: the testing API loads this module and must not load studies/

    return runner


def _monitored_chunk(scenarios: Sequence[Scenario], monitors) -> list[dict[str, Any]]:
    """Worker task: one chunk with monitors, on one thread (as the runner's own chunks)."""
    return _CORE.simulate_batch(list(scenarios), n_threads=1, monitors=monitors)


def evaluate(scenarios: Sequence[Scenario], n_jobs: int | None = None, monitors=None) -> list[dict[str, Any]]:
    """Flat metric dicts of every scenario, in input order."""
    scenarios = list(scenarios)
    if not scenarios:
        return []
    runner = _runner()
    progress.say(f"verify: a batch of {len(scenarios)} simulations")
    if runner is not None and len(scenarios) >= MIN_FOR_RUNNER:
        if monitors is None:
            # The runner's bar (rate, ETA, per chunk), on a terminal only (maglev.progress).
            return list(runner.evaluate(scenarios, n_jobs=n_jobs, progress=True))
        jobs = runner.resolve_n_jobs(n_jobs)
        size = runner.default_chunk_size(len(scenarios), jobs)
        tasks = [(scenarios[a:a + size], monitors) for a in range(0, len(scenarios), size)]
        out: list[dict[str, Any]] = []
        with progress.bar(len(scenarios), "simulate", unit="sim", leave=False) as bar:
            for _, res in runner.map_chunks(_monitored_chunk, tasks, n_jobs=jobs):  # in task order
                out.extend(res)
                bar.update(len(res))
        return out
    with progress.bar(len(scenarios), "simulate", unit="sim", leave=False) as bar:
        out = _CORE.simulate_batch(scenarios, n_threads=n_jobs, monitors=monitors)
        bar.update(len(out))
    return out


def evaluate_or_raise(scenarios: Sequence[Scenario], monitors=None) -> list[dict[str, Any]]:
    """:func:`evaluate`, as one batch, for callers that ran these scenarios one at a time with
    :func:`maglev.simulate.simulate`: a scenario the core refuses raises the core's own error
    here, as it did there, instead of becoming a status."""
    out = evaluate(scenarios, monitors=monitors)
    for sc, m in zip(scenarios, out):
        if m.get("status") == "error":
            _CORE.simulate(sc, record=False, monitors=monitors)  # raises
    return out


#: Below this many classifications the worker processes' start-up costs more than it saves.
MIN_CLASSIFY_FOR_RUNNER = 16


def _classify_chunk(scenarios: Sequence[Scenario], tol: float) -> list:
    """Worker task: the asymptotic class of each scenario (maglev.asymptotic.classify_scenario)."""
    return [classify_scenario(sc, tol)[0] for sc in scenarios]


def classify_all(scenarios: Sequence[Scenario], tol: float, n_jobs: int | None = None) -> list:
    """The asymptotic class of every scenario at tolerance ``tol``, in input order: each one is
    :func:`maglev.asymptotic.classify_scenario` of its scenario, computed in the study runner's
    worker processes when there are many (``tol`` is passed, not read from verify.tolerances
    there: a worker does not see an override of the parent's)."""
    scenarios = list(scenarios)
    runner = _runner()
    if runner is None or len(scenarios) < MIN_CLASSIFY_FOR_RUNNER:
        return _classify_chunk(scenarios, tol)
    jobs = runner.resolve_n_jobs(n_jobs)
    size = max(1, min(64, -(-len(scenarios) // (4 * jobs))))
    tasks = [(scenarios[a:a + size], tol) for a in range(0, len(scenarios), size)]
    progress.say(f"verify: {len(scenarios)} runs re-simulated with their signals and classified")
    out: list = []
    with progress.bar(len(scenarios), "classify", unit="run", leave=False) as bar:
        for _, res in runner.map_chunks(_classify_chunk, tasks, n_jobs=jobs):  # in task order
            out.extend(res)
            bar.update(len(res))
    return out


def engine() -> str:
    """Which engine :func:`evaluate` uses for large batches (for the report)."""
    return "studies.runner.evaluate" if _runner() is not None else "maglev.simulate.simulate_batch"

"""Batch evaluation of scenarios: the one place verify/ runs many simulations.

Uses the study runner ``studies.runner.evaluate`` (joblib workers over the batch kernel) when it
is importable, else the core's ``maglev.simulate_batch``. Both give, per scenario, one flat dict
of the kernel's metric record (:data:`maglev.kernel.METRIC_DTYPE` field names, ``status`` by
name, or ``status == "error"`` with a message for a scenario that could not be packed).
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
    try:
        from studies.runner import evaluate as runner_evaluate  # type: ignore
    except ImportError:
        return None
    return runner_evaluate


def record_to_dict(rec) -> dict[str, Any]:
    from maglev import kernel as K

    out: dict[str, Any] = {"status": K.STATUS_NAMES[int(rec["status"])]}
    for name in K.METRIC_DTYPE.names:
        if name == "status":
            continue
        kind = K.METRIC_DTYPE.fields[name][0].kind
        out[name] = int(rec[name]) if kind in "iu" else float(rec[name])
    return out


def evaluate(scenarios: Sequence[Scenario], n_jobs: int | None = None) -> list[dict[str, Any]]:
    """Flat metric dicts of every scenario, in input order."""
    scenarios = list(scenarios)
    if not scenarios:
        return []
    runner = _runner()
    if runner is not None and len(scenarios) >= MIN_FOR_RUNNER:
        return list(runner(scenarios, n_jobs=n_jobs, progress=False))
    from maglev.simulate import simulate_batch

    out = simulate_batch(scenarios, n_threads=n_jobs)
    return [record_to_dict(rec) for rec in out]


def engine() -> str:
    """Which engine :func:`evaluate` uses for large batches (for the report)."""
    return "studies.runner.evaluate" if _runner() is not None else "maglev.simulate_batch"

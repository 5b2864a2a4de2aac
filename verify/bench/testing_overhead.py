"""What the testing API costs over the simulations it runs: the ``testing`` section of ``maglev-ftc bench``.

The downstream property test measured is the one docs/testing.md starts with: scenarios of a
claim space drawn by :func:`verify.testing.scenarios`, each simulated (metrics only) and checked
by :func:`verify.testing.assert_converges` with the theorem's premises, under the ``ci``
hypothesis profile with ``n_examples`` examples. Its time is compared with the bare kernel calls
for the same examples: every scenario the test simulated (the examples hypothesis rejected for a
violated premise and the longer re-runs of slow examples included), run again

* through the compiled kernel alone, on records packed beforehand (``kernel_s``: the floor), and
* through :func:`maglev.simulate.simulate` (``simulate_s``: plus packing and the metric dicts).

The three are timed interleaved, ``repeats`` times, so that a load change on a shared machine
hits all of them; each ratio is the median of the per-repeat ratios. ``hypothesis_s`` is the
same strategy with an empty test body (hypothesis's engine, the draws and the scenario
construction, no simulation): what the test costs before it simulates anything (the scenario
construction, this package's part of it, was about a tenth of it, profiled).

The examples are drawn with hypothesis's pool of source literals empty
(:func:`verify.falsify.without_source_constants`, as verify's own searches draw). hypothesis
>= 6.131 draws about one value in twenty from the literals of every local module loaded, so
without it the 25 examples depended on which modules the process had imported, and the ratio
with them: at 1c08a04 the bench drew 25 examples whose kernel calls took 0.59 s (ratio 1.21),
the same function called from a script without the bench's other sections 27 examples taking
2.7 s (ratio 1.04), run times per example spanning 1 ms to 0.45 s. With the pool empty the
examples depend only on the test, the strategy and hypothesis's version: the row measures the
same test in every run and on every edit of the source.
"""

from __future__ import annotations

import hashlib
import statistics
import time
from typing import Any

import numpy as np
from hypothesis import given, settings

from maglev.simulate import kernel, metric_names, pack, signal_names, simulate

from ..context import scenario_key
from ..falsify import without_source_constants
from ..testing import _assertions as A
from ..testing._profiles import hypothesis_settings
from ..testing._strategies import SPACES, scenarios

__all__ = ["GOAL_RATIO", "examples_digest", "measure_overhead"]

#: The goal of issue 16: the property test takes at most this many times its kernel calls.
GOAL_RATIO = 1.2


def measure_overhead(n_examples: int = 25, t_end: float = 20.0, repeats: int = 5,
                     space: str = "paper-gains") -> dict[str, Any]:
    """Time the property test and its bare kernel calls (module docstring); medians in seconds."""
    if n_examples < 1 or repeats < 1:
        raise ValueError("n_examples and repeats must be >= 1")
    with without_source_constants() as patched:
        out = _measure(n_examples, t_end, repeats, space)
    out["source_constants"] = not patched
    return out


def examples_digest(examples) -> str:
    """The drawn scenarios, in order, as one short hash: equal digests, the same examples."""
    h = hashlib.sha256()
    for sc in examples:
        h.update(scenario_key(sc).encode())
    return h.hexdigest()[:16]


def _measure(n_examples: int, t_end: float, repeats: int, space: str) -> dict[str, Any]:
    strategy = scenarios(space)
    sp = SPACES[space]
    if t_end != sp.scenario(sp.nominal_u()).solver.t_end:  # the claim spaces' horizon is 20 s
        strategy = strategy.map(lambda sc: sc.with_updates({"solver.t_end": t_end}))
    profile = settings(**{**hypothesis_settings("ci"), "max_examples": n_examples})
    seen: list = []
    passed = [0]

    @profile
    @given(strategy)
    def downstream_test(sc):
        seen.append(sc)
        res = simulate(sc, record=False)
        A.assert_converges(res, premises=True)
        passed[0] += 1

    @profile
    @given(strategy)
    def hypothesis_only(sc):
        pass

    downstream_test()  # compiles or loads the kernel; fixes the examples (the profile is derandomized)
    examples = list(seen)
    # The longer re-runs assert_converges made, by the same rule, recorded instead of timed.
    reruns: list = []

    def recording_run(sc):
        reruns.append(sc)
        return simulate(sc, record=False).flat

    for sc in examples:
        A._decide(sc, simulate(sc, record=False).flat, A.default_tolerance(sc), True, run=recording_run)
    calls = examples + reruns
    packed = [(kernel(sc), pack(sc), len(metric_names(sc.law)), len(signal_names(sc.law))) for sc in calls]

    def bare_kernel() -> None:
        for k, pk, n_metrics, n_signals in packed:
            k.run(pk.P, pk.L, np.zeros((0, n_signals)), np.zeros((1, n_metrics)), 0, 1)

    def bare_simulate() -> None:
        for sc in calls:
            simulate(sc, record=False)

    def timed(fn) -> float:
        t0 = time.perf_counter()
        fn()
        return time.perf_counter() - t0

    rows = []
    for _ in range(repeats):
        seen.clear()
        passed[0] = 0
        row = {"property": timed(downstream_test)}
        if seen != examples:
            raise RuntimeError("the derandomized property test drew different examples on a second run")
        row["kernel"] = timed(bare_kernel)
        row["simulate"] = timed(bare_simulate)
        row["hypothesis"] = timed(hypothesis_only)
        rows.append(row)
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
    ratio_kernel = statistics.median(r["property"] / r["kernel"] for r in rows)
    ratio_simulate = statistics.median(r["property"] / r["simulate"] for r in rows)
    # What any test driven by hypothesis with these draws costs at least: its engine alone plus
    # the same kernel calls. Above GOAL_RATIO, the goal is out of reach of this package's code.
    floor = statistics.median((r["hypothesis"] + r["kernel"]) / r["kernel"] for r in rows)
    return {
        "space": space, "n_examples": n_examples, "t_end_s": t_end, "repeats": repeats,
        "examples_run": len(examples), "examples_digest": examples_digest(examples), "examples_passed": passed[0],
        "examples_rejected": len(examples) - passed[0], "longer_reruns": len(reruns), "kernel_calls": len(calls),
        "property_s": med["property"], "kernel_s": med["kernel"], "simulate_s": med["simulate"],
        "hypothesis_s": med["hypothesis"],
        "ratio_to_kernel": ratio_kernel, "ratio_to_simulate": ratio_simulate,
        "overhead_per_example_ms": 1e3 * (med["property"] - med["kernel"]) / len(examples),
        "hypothesis_per_example_ms": 1e3 * med["hypothesis"] / n_examples,
        "hypothesis_floor_ratio": floor,
        "goal_ratio": GOAL_RATIO, "goal_met": bool(ratio_kernel <= GOAL_RATIO),
    }

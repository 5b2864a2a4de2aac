"""Robustness-guided falsification, reported as ARCH-COMP's falsification track does.

A claim's margin (>= 0: satisfied) is minimised over a space's unit cube by scipy's differential
evolution, one run per seed (seeds from
``numpy.random.SeedSequence(root).spawn(n)``), each with a budget of simulations. Each
generation is simulated as one batch. Reported per claim: the falsification rate (runs that
found a margin < 0), the number of simulations each successful run needed, and the most
falsifying input as a ``maglev-ftc simulate ...`` command.

:func:`hypothesis_search` is the second searcher: hypothesis drives the same margin with
``hypothesis.target`` and, on a failure, shrinks it to a minimal example.

The margin is the robustness of the claim's STL formula (:class:`FormulaMargin`, computed by the
kernel's monitors, see :mod:`verify.stl`) wherever the claim has one; a plain function of the
metrics is a secondary score (see docs/verify-stl.md for which remain and why). A margin that
carries ``monitors`` has its simulations run with them. The margin and the report are
:mod:`verify.search`'s, shared with the PSY-TaLiRo searcher (:mod:`verify.psytaliro`).
"""

from __future__ import annotations

import math
import time
from contextlib import contextmanager
from typing import Any, Callable, Sequence

import numpy as np

from maglev.errors import UsageError
from maglev.params import Scenario
from maglev.seeds import streams
from maglev.simulate import simulate

from .evaluate import evaluate
from .psytaliro import psytaliro_falsify, require
from .search import FormulaMargin, Margin, SearchReport, SearchRun, monitors_of
from .space import Space


class _Falsified(Exception):
    pass


def margins(space: Space, U: np.ndarray, margin: Margin) -> tuple[np.ndarray, list[dict], list[Scenario]]:
    """Margins of the points U (rows of the unit cube), their metrics and scenarios. A refused
    scenario (status error) or an undefined margin (NaN) is NaN here; the caller counts it."""
    scs = [space.scenario(u) for u in U]
    ms = evaluate(scs, monitors=monitors_of(margin))
    prepare = getattr(margin, "prepare", None)  # a margin that simulates more: for the batch at once
    if prepare is not None:
        prepare(ms, scs)
    vals = np.array([margin(m, sc) if m.get("status") != "error" else math.nan for m, sc in zip(ms, scs)])
    return vals, ms, scs


#: The falsifiers ``maglev-ftc verify --falsifier`` accepts: the built-in differential evolution,
#: and PSY-TaLiRo's optimisers (``psytaliro`` alone: its global optimiser, dual annealing).
FALSIFIERS = ("de", "psytaliro", "psytaliro:uniform", "psytaliro:annealing")
_ACTIVE = ["de"]


@contextmanager
def using(name: str):
    """Within the block, :func:`falsify` searches with falsifier ``name`` (one of
    :data:`FALSIFIERS`)."""
    if name not in FALSIFIERS:
        raise UsageError(f"--falsifier: unknown falsifier {name!r} (allowed: {', '.join(FALSIFIERS)})")
    if name.startswith("psytaliro"):
        require()
    _ACTIVE.append(name)
    try:
        yield
    finally:
        _ACTIVE.pop()


def active() -> str:
    return _ACTIVE[-1]


def falsify(space: Space, margin: Margin, n_runs: int, budget: int, root_seed: int = 2024,
            popsize_total: int = 32, stop_on_falsify: bool = True, falsifier: str | None = None) -> SearchReport:
    """Minimise ``margin`` over ``space``, ``n_runs`` seeds of ``budget`` simulations each, with
    ``falsifier`` (default: the active one, see :func:`using`; 'de' is differential evolution)."""
    name = falsifier or active()
    if name.startswith("psytaliro"):
        opt = name.split(":", 1)[1] if ":" in name else "annealing"
        return psytaliro_falsify(space, margin, n_runs, budget, root_seed, optimizer=opt,
                                 stop_on_falsify=stop_on_falsify)
    if name != "de":
        raise UsageError(f"--falsifier: unknown falsifier {name!r} (allowed: {', '.join(FALSIFIERS)})")
    from scipy.optimize import differential_evolution

    rep = SearchReport(space.name, budget=budget, root_seed=root_seed)
    seeds = streams(root_seed, n_runs)
    popsize = max(2, math.ceil(popsize_total / space.ndim))
    for ss in seeds:
        run = SearchRun(seed_entropy=int(ss.generate_state(1)[0]))

        def mapper(func, population, run=run):
            xs = np.array(list(population))
            left = budget - run.simulations
            if left <= 0:
                raise _Falsified()  # budget exhausted: stop the search the same way
            xs_eval = xs[:left]
            vals, ms_eval, _ = margins(space, xs_eval, margin)
            for j, v in enumerate(vals):
                run.simulations += 1
                if math.isnan(v):
                    if ms_eval[j].get("status") == "error":
                        run.errors += 1
                    else:
                        run.undecided += 1
                    vals[j] = math.inf  # the search moves away from it; it is counted, not passed
                    continue
                if v < run.best_margin:
                    run.best_margin, run.best_u = float(v), [float(x) for x in xs_eval[j]]
                if v < 0 and run.sims_to_falsify is None:
                    run.sims_to_falsify = run.simulations
            if run.falsified and stop_on_falsify:
                raise _Falsified()
            out = list(vals) + [math.inf] * (len(xs) - len(xs_eval))
            return out

        t0 = time.perf_counter()
        try:
            differential_evolution(
                lambda x: 0.0, [(0.0, 1.0)] * space.ndim, workers=mapper, updating="deferred",
                popsize=popsize, maxiter=10_000, polish=False, init="latinhypercube", tol=0.0,
                seed=np.random.default_rng(ss))
        except _Falsified:
            pass
        run.seconds = time.perf_counter() - t0
        rep.runs.append(run)
    return rep


@contextmanager
def without_source_constants():
    """hypothesis (>= 6.131) draws about one value in twenty from the literals of every local
    module loaded (``providers._get_local_constants``), so a derandomized search's examples
    changed with any edit of the project's source, even of code the search never runs (a new
    constant in the integrator moved the quick profile's third example). Inside verify's
    searches that pool is empty: a derandomized profile draws the same examples whatever the
    source, for a given hypothesis version. A private API: where it is absent, nothing is
    patched, and the result says so (``source_constants``)."""
    try:
        from hypothesis.internal.conjecture import providers
        from hypothesis.internal.constants_ast import Constants
    except ImportError:
        yield False
        return
    original = getattr(providers, "_get_local_constants", None)
    cache = getattr(getattr(providers, "CONSTANTS_CACHE", None), "cache", None)
    if original is None or cache is None:
        yield False
        return
    empty = Constants()
    providers._get_local_constants = lambda: empty
    cache.clear()  # it holds the pools drawn from, per choice type
    try:
        yield True
    finally:
        providers._get_local_constants = original
        cache.clear()


def hypothesis_search(space: Space, margin: Margin, max_examples: int, derandomize: bool = True,
                      seed: int | None = None, guide: FormulaMargin | None = None) -> dict[str, Any]:
    """Search ``space`` with hypothesis, guided by ``target(-margin)``; a failing point is
    shrunk. Returns the number of examples run and the minimal failing point (or None).

    ``guide``: a formula's robustness for ``target`` to climb instead, where ``margin`` is a
    secondary score that decides the failure but is flat over most of the space (the premised
    convergence margin is 1.0 wherever a premise fails or the run converges); then
    ``min_margin`` reports the guide's least robustness and ``min_decision_margin`` the margin's."""
    from hypothesis import HealthCheck, given, settings, target
    from hypothesis import seed as hseed

    if guide is not None and monitors_of(margin) is not None:
        raise ValueError("hypothesis_search: a guide goes with a margin that needs no monitors of its own")
    monitors = monitors_of(guide) if guide is not None else monitors_of(margin)
    state: dict[str, Any] = {"n": 0, "fail_u": None, "fail_margin": None, "min_margin": math.inf,
                             "min_decision_margin": math.inf, "undecided": 0}

    @settings(max_examples=max_examples, derandomize=derandomize, deadline=None, database=None,
              suppress_health_check=list(HealthCheck), print_blob=False, report_multiple_bugs=False)
    @given(space.strategy())
    def prop(u):
        state["n"] += 1
        sc = space.scenario(u)
        m = simulate(sc, record=False, monitors=monitors).flat
        v = margin(m, sc)
        g = guide(m, sc) if guide is not None else v
        if not math.isnan(g):
            state["min_margin"] = min(state["min_margin"], g)
            target(-max(min(g, 50.0), -50.0), label="negative robustness" if guide is not None else "negative margin")
        if math.isnan(v):
            state["undecided"] += 1
            return
        state["min_decision_margin"] = min(state["min_decision_margin"], v)
        if v < 0:
            state["fail_u"], state["fail_margin"] = list(u), v
            raise AssertionError(f"margin {v:.3g} < 0")

    if seed is not None and not derandomize:
        prop = hseed(seed)(prop)
    with without_source_constants() as patched:
        try:
            prop()
        except AssertionError:
            pass
    return {"searcher": "hypothesis (target + shrinking)", "space": space.name,
            "source_constants": not patched,
            "guide": guide.name if guide is not None else None,
            "examples": state["n"], "undecided_examples": state["undecided"],
            "seed": None if derandomize else seed, "derandomize": derandomize,
            "falsified": state["fail_u"] is not None,
            "min_margin": state["min_margin"], "min_decision_margin": state["min_decision_margin"],
            "minimal_failing_u": state["fail_u"],
            "minimal_failing_margin": state["fail_margin"]}


def minimize_departure(space: Space, u: Sequence[float], fails: Callable[[dict, Scenario], bool],
                       passes: int = 2) -> tuple[list[float], int]:
    """Greedy delta debugging towards the paper: reset one coordinate at a time to the paper's
    value and keep the reset while the point still fails. Returns the reduced point (every
    coordinate left differs from the paper's and is needed for the failure, one at a time) and
    the number of simulations spent."""
    u = list(u)
    nominal = space.nominal_u()
    sims = 0
    for _ in range(passes):
        changed = False
        for i in range(space.ndim):
            if abs(u[i] - nominal[i]) < 1e-12:
                continue
            trial = list(u)
            trial[i] = nominal[i]
            sc = space.scenario(trial)
            sims += 1
            if fails(simulate(sc, record=False).flat, sc):
                u, changed = trial, True
        if not changed:
            break
    return u, sims


def departures(space: Space, u: Sequence[float]) -> dict[str, Any]:
    """The coordinates of ``u`` that differ from the paper's values, with their values."""
    nominal = space.nominal_u()
    pt = space.point(u)
    return {d.name: pt[d.name] for d, x, n in zip(space.dims, u, nominal) if abs(x - n) > 1e-12}

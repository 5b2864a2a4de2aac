"""PSY-TaLiRo as a second falsifier, on the same spaces, formulas and simulation budgets.

PSY-TaLiRo (``pip install psy-taliro``, the Python successor of S-TaLiRo) drives an optimiser
over a box of static inputs and minimises a cost. Here the box is a space's unit cube
(:mod:`verify.space`: the same points the built-in differential evolution searches), the cost is
the margin the built-in search minimises (a formula's robustness, computed by the kernel's
monitors: :class:`verify.search.FormulaMargin`), one run per seed with the seeds spawned from
the same root (``numpy.random.SeedSequence(root).spawn(n)``), and the budget is the number of
simulations. Two of its optimisers:

* ``uniform``: :class:`staliro.optimizers.UniformRandom`, uniform sampling of the cube (the
  baseline every ARCH-COMP report carries);
* ``annealing``: :class:`staliro.optimizers.DualAnnealing`, scipy's generalised simulated
  annealing without local search, PSY-TaLiRo's global optimiser.

Both stop at the first negative cost. The result is a :class:`verify.search.SearchReport`, as
the built-in search returns, so the claims and the comparison (:mod:`verify.falsifiers`) read
either the same way. PSY-TaLiRo evaluates one sample at a time (no batch), so a run costs a
single-trajectory simulation per sample. A sample the core refuses or whose robustness is
undefined gets a large finite cost (annealing cannot compare infinities) and is counted, as the
built-in search counts it.
"""

from __future__ import annotations

import math
import time

import numpy as np

from maglev.errors import UsageError
from maglev.params import ParameterError
from maglev.simulate import simulate

from .search import SearchReport, SearchRun, monitors_of
from .space import Space

__all__ = ["OPTIMIZERS", "INSTALL", "available", "require", "psytaliro_falsify"]

OPTIMIZERS = ("uniform", "annealing")
INSTALL = "pip install -e '.[stl]'"
#: The cost of a sample without a robustness (refused, or undecided): finite, far above any.
_UNDEFINED_COST = 1e300


def available() -> bool:
    try:
        import staliro  # noqa: F401
    except ImportError:
        return False
    return True


def require() -> None:
    """One-line error (exit 2) when PSY-TaLiRo is not installed."""
    if not available():
        raise UsageError(f"--falsifier psytaliro: PSY-TaLiRo is not installed; install the STL extra: {INSTALL}")


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("psy-taliro")
    except metadata.PackageNotFoundError:
        return "unknown"


def psytaliro_falsify(space: Space, margin, n_runs: int, budget: int, root_seed: int = 2024,
                      optimizer: str = "annealing", stop_on_falsify: bool = True) -> SearchReport:
    """Minimise ``margin`` over ``space`` with PSY-TaLiRo's ``optimizer``, ``n_runs`` seeds of
    ``budget`` simulations each."""
    require()
    if optimizer not in OPTIMIZERS:
        raise UsageError(f"psytaliro optimizer must be one of {', '.join(OPTIMIZERS)}, got {optimizer!r}")
    import staliro
    from staliro.optimizers import DualAnnealing, UniformRandom

    monitors = monitors_of(margin)
    rep = SearchReport(space.name, budget=budget, root_seed=root_seed)
    rep.searcher = f"PSY-TaLiRo {_version()} {'UniformRandom' if optimizer == 'uniform' else 'DualAnnealing'}"
    stop = 0.0 if stop_on_falsify else None
    for ss in np.random.SeedSequence(root_seed).spawn(n_runs):
        seed = int(ss.generate_state(1)[0]) or 1
        run = SearchRun(seed_entropy=seed)

        class Cost(staliro.CostFunc):
            def evaluate(self, inputs, run=run):
                if run.simulations >= budget:  # the optimiser's own count may run over: no more simulations
                    return staliro.Result(_UNDEFINED_COST, None)
                u = [float(inputs.static[d.name]) for d in space.dims]
                run.simulations += 1
                try:
                    sc = space.scenario(u)
                    m = simulate(sc, record=False, monitors=monitors).flat
                except ParameterError:
                    run.errors += 1
                    return staliro.Result(_UNDEFINED_COST, None)
                v = margin(m, sc)
                if math.isnan(v):
                    run.undecided += 1
                    return staliro.Result(_UNDEFINED_COST, None)
                if v < run.best_margin:
                    run.best_margin, run.best_u = float(v), u
                if v < 0 and run.sims_to_falsify is None:
                    run.sims_to_falsify = run.simulations
                return staliro.Result(float(v), None)

        opt = UniformRandom(min_cost=stop) if optimizer == "uniform" else DualAnnealing(min_cost=stop)
        options = staliro.TestOptions(runs=1, iterations=budget, seed=seed,
                                      static_inputs={d.name: (0.0, 1.0) for d in space.dims})
        t0 = time.perf_counter()
        staliro.staliro(Cost(), opt, options)
        run.seconds = time.perf_counter() - t0
        rep.runs.append(run)
    return rep

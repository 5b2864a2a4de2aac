"""The re-runs verify batches (a search generation's longer runs, the realistic-model runs)
give the numbers that one run at a time gave."""

from __future__ import annotations

import numpy as np

import verify.claim_checks as CC
from verify.evaluate import evaluate, evaluate_or_raise
from verify.space import THEOREM


def _open_points(n: int = 64, seed: int = 0):
    U = np.random.default_rng(seed).random((n, THEOREM.ndim))
    scs = [THEOREM.scenario(u) for u in U]
    return scs, evaluate(scs)


def test_prepared_premised_margin_equals_the_unprepared_one(monkeypatch):
    scs, ms = _open_points()
    opened = [i for i, m in enumerate(ms) if CC._PremisedConvergence._open(m)]
    assert opened, "no slow point among the draws: draw more, or the test checks nothing"
    alone = CC._PremisedConvergence()
    expected = [alone(m, sc) for m, sc in zip(ms, scs)]

    batched = CC._PremisedConvergence()
    batched.prepare(ms, scs)
    prepared = len(batched._runs)
    assert prepared >= len(opened)  # every open point's extended run, and the long ones
    simulated = []
    real = CC.simulate
    monkeypatch.setattr(CC, "simulate", lambda *a, **k: simulated.append(a) or real(*a, **k))
    got = [batched(m, sc) for m, sc in zip(ms, scs)]
    assert got == expected
    assert not batched._runs, "a prepared run was not used"
    assert not simulated, "the margin simulated a run prepare had run"


def test_batched_metrics_are_one_runs_metrics():
    scs, ms = _open_points(6, seed=1)
    assert evaluate_or_raise(scs) == [CC._metrics(sc) for sc in scs]

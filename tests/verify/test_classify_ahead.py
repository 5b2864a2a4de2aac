"""Context classifies ahead, on the workers, the samples whose limit needs their recorded signals:
the limits are the same as one classification at a time."""

from __future__ import annotations

import json
from dataclasses import replace

import verify.evaluate as E
from verify.context import Context
from verify.profiles import PROFILES
from verify.space import GLOBAL

#: points of the global space: violent transients, several of them classified from their signals
TINY = replace(PROFILES["quick"], name="tiny", mc={**PROFILES["quick"].mc, "global": 32})


def test_classified_ahead_equals_one_at_a_time(monkeypatch):
    monkeypatch.setattr(E, "MIN_CLASSIFY_FOR_RUNNER", 1)  # the workers even for a few
    ctx = Context(TINY, out_dir=None, figures=False)
    rec = ctx.monte_carlo(ctx.space(GLOBAL))
    n = len(rec["metrics"])
    ahead = [ctx.limit(rec, i) for i in range(n)]
    classified = sum("classification" in d for d in ahead)
    assert classified >= 2, "the sample no longer exercises the classification: draw more points"
    ctx._classes.clear()
    rec["limits"] = {}  # present: limit() classifies as it goes, one scenario at a time
    one_by_one = [ctx.limit(rec, i) for i in range(n)]
    assert json.dumps(ahead, sort_keys=True, default=str) == json.dumps(one_by_one, sort_keys=True, default=str)

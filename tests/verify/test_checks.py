"""Margins, the chattering index and the 'about N %' rule."""

import numpy as np

from verify import checks as C
from verify import tolerances as T
from verify.evaluate import evaluate
from maglev.experiments import experiment


def test_margins_have_the_sign_of_the_claim():
    ok, passive = evaluate([experiment(1, 2), experiment(1, 2, "passive")])
    assert C.converged(ok) and C.convergence_margin(ok, 15.0) > 0
    assert C.lyapunov_margin(ok) > 0 and C.sqrt_margin(ok) > 0
    assert passive["status"] == "drop" and C.convergence_margin(passive, 15.0) < C.STOPPED_MARGIN + 1e-9


def test_chattering_index_separates_smooth_from_switching():
    t = np.arange(0, 1, 1e-3)
    smooth = 30 + 5 * np.sin(2 * np.pi * t)
    switching = smooth + 0.5 * np.sign(np.sin(2 * np.pi * 200 * t))
    assert C.chattering_index(t, smooth) < 1.05
    assert C.chattering_index(t, switching) > 10 * T.CHATTER_INDEX_MAX


def test_reported_matches_uses_the_documented_band():
    assert C.reported_matches(5.0, 5.5) and not C.reported_matches(1.58, 5.5)
    assert not C.reported_matches(None, 9.0)


def test_the_falsifier_counts_refused_samples_apart_and_the_evidence_says_so(monkeypatch):
    """A scenario the core refuses (status error) is an error of the search, never a success:
    it does not lower the margin, it is counted, and the claim's evidence states the rate."""
    import verify.falsify as F
    from verify.claims import refused_note
    from verify.space import PAPER

    real = F.evaluate

    def half_refused(scs, **kw):  # (evaluate may be given the formulas' monitors)
        return [{"status": "error", "error": "refused"} if i % 2 else m for i, m in enumerate(real(scs, **kw))]

    monkeypatch.setattr(F, "evaluate", half_refused)
    seen = []
    s = F.falsify(PAPER, lambda m, sc: seen.append(m["status"]) or 1.0, n_runs=1, budget=8).summary()
    assert "error" not in seen                          # the margin never saw a refused sample
    assert s["simulations_total"] == 8 and s["refused_samples"] == 4 and s["refused_rate"] == 0.5
    assert s["falsification_rate"] == 0.0 and s["best_margin"] == 1.0
    assert "4/8 falsifier samples (50.0%) were refused" in refused_note(s)
    assert refused_note({**s, "refused_samples": 0}) == ""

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

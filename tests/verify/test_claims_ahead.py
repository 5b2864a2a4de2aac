"""The claims a report run starts ahead in a second worker (verify.claims.AHEAD) give the rows,
the simulation count and the figures that the parent gives running them itself."""

from __future__ import annotations

import json

import pytest

import maglev.registry as R
import verify.claims as VC
from verify.drawing import Drawer
from verify.profiles import Profile

TINY = Profile("tiny", {"theorem": 4, "paper-gains": 4, "full-model": 3, "global": 4}, de_runs=1, de_budget=8,
               hypothesis_examples=2, derandomize=True, max_extended=2)
IDS = ["exp1-liftoff", "full-model", "realistic-model", "no-chattering"]

#: The default run's selection, and the claims it starts ahead in AHEAD's place: realistic-model
#: (of AHEAD: the full plant in the second worker) and, for full-model, global-stability, the
#: cheapest claim whose counterexample the oracle confirms and whose figures (the counterexample,
#: the failure region) the second worker draws. full-model ahead, as verify runs it, costs its
#: oracle confirmation twice (~20 s each): the slow twin below.
IDS_CHEAP = ["global-stability", "exp1-liftoff", "realistic-model", "no-chattering"]
AHEAD_CHEAP = ("global-stability", "realistic-model")


def _strip(rows):
    return json.dumps([{k: v for k, v in r.items() if k != "seconds"} for r in rows], sort_keys=True, default=str)


@pytest.fixture
def builtins_only(monkeypatch):
    """This process's registry as a fresh process has it: earlier tests in the same worker
    register laws from outside (the bench's copy of the adaptive law, with its own section),
    whose sections the parent's scenarios would list and the second worker's would not."""
    R._load_builtins()
    monkeypatch.setattr(R, "_LAWS", {k: v for k, v in R._LAWS.items() if R.is_builtin(v)})
    monkeypatch.setattr(R, "_SECTIONS_CACHE", {})


def _rows_ahead_are_the_parents_rows(ids, drawn, tmp_path, monkeypatch):
    submitted = []
    real = Drawer.submit
    monkeypatch.setattr(Drawer, "submit", lambda self, fn, *a: submitted.append((fn.__name__, a[1] if len(a) > 1 else None))
                        or real(self, fn, *a))
    rows_ahead, info_ahead = VC.run_claims(ids, TINY, out_dir=tmp_path / "ahead")
    ahead = [c for c in VC.AHEAD if c in ids]
    assert ahead and [c for f, c in submitted if f == "_claim_ahead"] == ahead, \
        "the run did not start its claims ahead: the test compares nothing"

    monkeypatch.setenv("MAGLEV_VERIFY_ONE_PROCESS", "1")
    submitted.clear()
    rows_here, info_here = VC.run_claims(ids, TINY, out_dir=tmp_path / "here")
    assert not submitted
    assert [r["id"] for r in rows_ahead] == ids
    assert _strip(rows_ahead) == _strip(rows_here)
    assert info_ahead["simulations"] == info_here["simulations"]
    figures = sorted(p.name for p in (tmp_path / "here").glob("*.png"))
    assert figures == sorted(p.name for p in (tmp_path / "ahead").glob("*.png"))
    assert {f"counterexample-{c}.png" for c in drawn} <= set(figures)  # the figures compared include these
    for name in figures:
        assert (tmp_path / "ahead" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()


def test_rows_ahead_are_the_parents_rows(tmp_path, monkeypatch, builtins_only):
    monkeypatch.setattr(VC, "AHEAD", AHEAD_CHEAP)
    _rows_ahead_are_the_parents_rows(IDS_CHEAP, ("global-stability", "exp1-liftoff"), tmp_path, monkeypatch)


def test_a_record_computed_ahead_is_adopted_by_the_parent_not_computed_again(tmp_path, monkeypatch, builtins_only):
    """paper-gains-convergence ahead computes the paper-gains space's Monte Carlo record, which
    sqrt-feasibility, run by the parent, reads too: the parent adopts the worker's record
    (Context.adopt), so the rows and the simulation count are one process's (without the
    adoption the parent runs the sample again and counts it twice)."""
    monkeypatch.setattr(VC, "AHEAD", ("paper-gains-convergence",))
    _rows_ahead_are_the_parents_rows(["paper-gains-convergence", "sqrt-feasibility", "no-chattering"], (), tmp_path,
                                     monkeypatch)


@pytest.mark.slow
def test_rows_of_the_claims_verify_runs_ahead_are_the_parents_rows(tmp_path, monkeypatch, builtins_only):
    _rows_ahead_are_the_parents_rows(IDS, ("exp1-liftoff", "full-model"), tmp_path, monkeypatch)


def test_what_is_not_started_ahead(builtins_only, tmp_path):
    assert VC._ahead(IDS, "adaptive", None, True) == ("full-model", "realistic-model")
    assert VC._ahead(IDS, "adaptive", object(), True) == ()          # the deep profile's engine
    assert VC._ahead(IDS, "adaptive", None, False) == ()             # one core, or no figures
    assert VC._ahead(["full-model"], "adaptive", None, True) == ()   # alone: nothing to overlap


def test_nothing_is_started_ahead_once_a_law_from_outside_is_registered(builtins_only, tmp_path):
    """Its section is in every scenario this process dumps, and not in a fresh worker's."""
    from verify.bench.sections import _external_copy

    R.get_law(_external_copy(tmp_path))
    assert VC._ahead(IDS, "adaptive", None, True) == ()

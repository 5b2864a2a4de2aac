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


def test_rows_ahead_are_the_parents_rows(tmp_path, monkeypatch, builtins_only):
    submitted = []
    real = Drawer.submit
    monkeypatch.setattr(Drawer, "submit", lambda self, fn, *a: submitted.append(fn.__name__) or real(self, fn, *a))
    rows_ahead, info_ahead = VC.run_claims(IDS, TINY, out_dir=tmp_path / "ahead")
    assert submitted.count("_claim_ahead") == 2, "the run did not start its claims ahead: the test compares nothing"

    monkeypatch.setenv("MAGLEV_VERIFY_ONE_PROCESS", "1")
    submitted.clear()
    rows_here, info_here = VC.run_claims(IDS, TINY, out_dir=tmp_path / "here")
    assert not submitted
    assert [r["id"] for r in rows_ahead] == IDS
    assert _strip(rows_ahead) == _strip(rows_here)
    assert info_ahead["simulations"] == info_here["simulations"]
    figures = sorted(p.name for p in (tmp_path / "here").glob("*.png"))
    assert figures == sorted(p.name for p in (tmp_path / "ahead").glob("*.png"))
    for name in figures:
        assert (tmp_path / "ahead" / name).read_bytes() == (tmp_path / "here" / name).read_bytes()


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

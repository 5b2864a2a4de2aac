"""The peer comparison (verify/bench/peers/): a missing peer is reported, numbalsoda on the
kernel's vector field reproduces the oracle, the bench's single-run ratios are the interleaved
rounds' (the JAX transcription's tests: test_diffrax_jax.py)."""

import builtins
import importlib.util
import json
import math

import numpy as np
import pytest

from maglev.experiments import experiment, hold_scenario
from verify.bench import report, sections
from verify.bench.peers import common, compare, diffrax_jax, numbalsoda_lsoda

_HAS_NUMBALSODA = importlib.util.find_spec("numbalsoda") is not None
_HAS_DIFFRAX = importlib.util.find_spec("jax") is not None and importlib.util.find_spec("diffrax") is not None


def _without(monkeypatch, packages):
    real = builtins.__import__

    def fake(name, *args, **kwargs):
        if name.split(".")[0] in packages:
            raise ImportError(f"No module named {name!r}")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake)


@pytest.fixture
def no_optional_peers(monkeypatch):
    """Every import of numbalsoda, jax or diffrax fails, as on a machine without the extras."""
    _without(monkeypatch, ("numbalsoda", "jax", "jaxlib", "diffrax"))


@pytest.fixture
def no_jax(monkeypatch):
    """Every import of jax or diffrax fails: the diffrax peer is reported missing, not traced and
    compiled (~9 s); test_diffrax_jax.py is about it."""
    _without(monkeypatch, ("jax", "jaxlib", "diffrax"))


def test_a_missing_peer_is_reported_not_raised(no_optional_peers):
    sc = experiment(1, 2)
    for fn in (numbalsoda_lsoda.peer_numbalsoda, diffrax_jax.peer_diffrax):
        out = fn(sc, "e1c2", repeats=1)
        assert out["available"] is False
        assert "pip install -e '.[peers]'" in out["note"]
        assert math.isnan(out["time_s"])
    assert "gfortran" in numbalsoda_lsoda.peer_numbalsoda(sc)["note"]
    assert diffrax_jax.diffrax_batch([sc], 1e-8)["available"] is False


def test_compare_single_reports_missing_peers_side_by_side_as_json(no_optional_peers):
    sc = experiment(1, 2).with_updates({"solver.t_end": 6.0})
    doc = compare.compare_single({"short": sc}, repeats=1, ladder=(1e-8,), scipy_repeats=1)
    json.dumps(doc, allow_nan=False)  # JSON-ready: no NaN, no numpy
    rows = {p["peer"]: p for p in doc["scenarios"][0]["peers"]}
    assert len(rows) == 5
    kern = next(p for name, p in rows.items() if name.startswith("maglev-ftc"))
    assert kern["available"] and kern["meets_target"] and kern["max_gap_error_m"] <= common.TARGET_GAP_ERROR_M
    assert kern["time_vs_kernel"] == 1.0
    assert 0.0 < kern["rhs_evaluation_s"] < kern["time_s_integration_only"]  # one call of many
    lsoda = next(p for name, p in rows.items() if name.startswith("scipy solve_ivp LSODA"))
    assert lsoda["available"] and lsoda["max_gap_error_m"] <= 1e-8
    missing = [p for p in rows.values() if not p["available"]]
    assert len(missing) == 2 and all("pip install" in p["note"] for p in missing)
    assert doc["load_avg_start"] is None or len(doc["load_avg_start"]) == 3
    assert not any(k.startswith("_") for p in rows.values() for k in p)  # the timed callables stay out
    inter = doc["scenarios"][0]["interleaved"]  # the kernel's three figures, no peer to divide by
    assert set(inter["median_time_s"]) == {"kernel", "kernel_run_only", "kernel_integration_only"}
    assert inter["ratios"] == {}
    t = inter["median_time_s"]
    assert t["kernel_integration_only"] < t["kernel"]


@pytest.mark.skipif(not _HAS_NUMBALSODA, reason="numbalsoda is not installed")
def test_the_single_run_ratios_are_medians_of_interleaved_rounds(monkeypatch, no_jax):
    doc = compare.compare_single({"hold": hold_scenario()}, repeats=1, ladder=(1e-7,), scipy_repeats=1, rounds=5)
    inter = doc["scenarios"][0]["interleaved"]
    assert inter["rounds"] == 5 and inter["block"] == compare.INTERLEAVED_BLOCK
    nb = next(p["peer"] for p in doc["scenarios"][0]["peers"] if p["peer"].startswith("numbalsoda"))
    for base in ("kernel", "kernel_run_only", "kernel_integration_only"):
        r = inter["ratios"][f"{nb} / {base}"]
        assert r["min_max"][0] <= r["median"] <= r["min_max"][1]
    # the bench's headline ratio is the rounds' median, not the ratio of the block medians
    monkeypatch.setattr(compare, "compare_single", lambda repeats: doc)
    out = sections.bench_single(quick=True)
    assert out["scenarios"][0]["ratios"]["numbalsoda_over_kernel"] == inter["ratios"][f"{nb} / kernel"]["median"]
    assert out["scenarios"][0]["ratios"]["from_interleaved_rounds"] is True
    rows = report.headline({"single": out})
    assert rows[0]["what"].endswith("(medians of 5 interleaved rounds)")
    # the accounting: the rhs's cost and each solver's evaluations, and simulate()'s Python part
    # against numbalsoda's whole solve (what the goal is up against)
    acct = next(r for r in rows if "one rhs evaluation" in r["what"])
    kern = next(p for p in out["scenarios"][0]["peers"] if p["peer"].startswith("maglev-ftc"))
    n_kernel = kern["integration_only_stats"]["rhs_evaluations"]
    assert acct["what"].endswith("evaluations: kernel, numbalsoda, solve_ivp LSODA")
    assert acct["measured"].startswith(f"{1e9 * kern['rhs_evaluation_s']:.1f} ns / {n_kernel:.0f}, ")
    py = next(r for r in rows if "Python part alone" in r["what"])
    t = inter["median_time_s"]
    if t["kernel"] > t["kernel_run_only"]:
        assert py["measured"] == pytest.approx((t["kernel"] - t["kernel_run_only"]) / t[nb])
    else:  # a difference of two medians below 0 is noise, and is said to be (not printed as a time)
        assert py["measured"].startswith("not resolved")
    # forced: the run alone's median above simulate()'s
    t_noisy = {**t, "kernel_run_only": t["kernel"] * 1.05}
    noisy = {"single": {**out, "scenarios": [{**out["scenarios"][0], "interleaved": {**inter, "median_time_s": t_noisy}}]}}
    row = next(r for r in report.headline(noisy) if "Python part alone" in r["what"])
    assert isinstance(row["measured"], str) and row["measured"].startswith("not resolved")


@pytest.mark.skipif(not _HAS_NUMBALSODA, reason="numbalsoda not installed (pip install -e '.[peers]', needs gfortran)")
def test_numbalsoda_on_the_kernels_vector_field_reproduces_the_oracle():
    sc = experiment(1, 2)
    err = numbalsoda_lsoda.numbalsoda_error(sc, 1e-8)
    assert err <= 1e-8
    # and the timed form (segment ends only) ends where the grid run ends
    Y, y_end, segments = numbalsoda_lsoda.lsoda_solve(sc, 1e-8, common.reference(sc).t)
    _, y_end2, _ = numbalsoda_lsoda.lsoda_solve(sc, 1e-8)
    assert segments == len(common.breakpoints(sc)) + 1
    np.testing.assert_allclose(y_end2[[0, 2]], Y[-1, [0, 2]], rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.skipif(not (_HAS_NUMBALSODA and _HAS_DIFFRAX), reason="the optional peers are not installed")
def test_every_peer_meets_the_target_on_the_papers_case():
    doc = compare.compare_single({"e1c2": experiment(1, 2)}, repeats=1)
    for p in doc["scenarios"][0]["peers"]:
        assert p["available"], p["note"]
        assert p["max_gap_error_m"] <= common.TARGET_GAP_ERROR_M, p

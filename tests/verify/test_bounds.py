"""The bounds on sampled verdicts (verify/bounds.py), the failure regions (verify/regions.py),
the samplers (verify/space.py) and the report that prints them.

Each bound is checked against what defines it, not against the code that computes it: the
closed form with no failure, the beta quantile of the Clopper-Pearson construction, the tail
probability it must leave, and its coverage over repeated binomial draws.
"""

import json
from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import beta, binom

from maglev.seeds import streams
from verify.bounds import Tally, interval, upper_bound
from verify.space import GLOBAL, THEOREM, discrepancy


# -- the bound itself ------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 10, 61, 200, 292, 100_000])
def test_no_failure_bound_is_the_closed_form_and_the_rule_of_three(n):
    assert upper_bound(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-9)
    if n >= 200:
        assert upper_bound(0, n) == pytest.approx(3 / n, rel=0.01)  # -ln(0.05) = 2.996


@pytest.mark.parametrize("k,n", [(1, 10), (3, 61), (11, 300), (133, 200), (24, 292), (9, 10), (500, 100_000)])
def test_bound_is_the_clopper_pearson_beta_quantile_and_leaves_five_percent(k, n):
    ub = upper_bound(k, n)
    assert ub == pytest.approx(beta.ppf(0.95, k + 1, n - k), rel=1e-7)
    # the defining property: at p = ub, seeing <= k failures has probability exactly 5 %
    assert binom.cdf(k, n, ub) == pytest.approx(0.05, rel=1e-5)
    assert k / n < ub < upper_bound(k + 1, n)


def test_bound_edges():
    assert upper_bound(0, 0) is None and interval(0, 0) is None
    assert upper_bound(5, 5) == 1.0
    lo, hi = interval(3, 61)
    assert lo == pytest.approx(beta.ppf(0.025, 3, 59)) and hi == pytest.approx(beta.ppf(0.975, 4, 58))


@pytest.mark.parametrize("p,n", [(0.003, 300), (0.02, 61), (0.3, 200)])
def test_bound_covers_the_true_probability_at_least_95_percent_of_the_time(p, n):
    ks = np.random.default_rng(streams(15, 1)[0]).binomial(n, p, size=4000)
    ub = {k: upper_bound(int(k), n) for k in np.unique(ks)}
    covered = np.mean([p <= ub[k] for k in ks])
    # exact: >= 0.95 in expectation; 4000 draws put 3 sigma at 0.01
    assert covered >= 0.94


# -- the tally -----------------------------------------------------------------------------------


def test_tally_counts_random_samples_only_and_splits_by_implicit_premise():
    t = Tally("theorem", n_random=10, sampler="sobol")
    for i in range(8):
        t.add(i, failed=i in (2, 5), violated=["feasible"] if i in (5, 6) else [])
    t.skip(8)
    t.skip(9)
    t.add(10, True)  # a corpus point: re-checked, not counted
    t.add(11, True, ["feasible"])
    s = t.summary()
    assert s["random_samples"] == 10 and s["undecided"] == 2
    assert s["stated"] == {"n": 8, "failed": 2, "fraction": 0.25, "upper_bound": upper_bound(2, 8)}
    assert s["implicit"] == {"n": 6, "failed": 1, "fraction": 1 / 6, "upper_bound": upper_bound(1, 6)}
    assert s["corpus"] == {"points": 2, "failed": 2, "failed_meeting_implicit_premises": 1}
    assert s["failures_by_violated_premise"] == {"feasible": 1, "none (meets every implicit premise)": 1}
    assert "log-uniform" in s["measure"] and "Clopper-Pearson" in s["method"]


# -- the samplers ----------------------------------------------------------------------------------


def test_samplers_are_reproducible_and_sobol_fills_the_cube_more_evenly():
    a = THEOREM.sample(256, streams(7, 1)[0], "sobol")
    b = THEOREM.sample(256, streams(7, 1)[0], "sobol")
    u = THEOREM.sample(256, streams(7, 1)[0], "uniform")
    assert np.array_equal(a, b) and a.shape == u.shape == (256, THEOREM.ndim)
    assert ((a >= 0) & (a < 1)).all()
    assert discrepancy(a)["value"] < discrepancy(u)["value"]
    with pytest.raises(ValueError, match="sampler"):
        THEOREM.sample(4, 0, "latin")


def test_samplers_agree_on_a_known_failure_measure_within_their_spread():
    """A failure set of known measure (0.02 of the cube): both samplers' fractions lie within
    the binomial spread of it, and each one's upper bound covers it."""
    p = 0.02
    n = 4096
    for sampler in ("sobol", "uniform"):
        for s in range(3):
            U = THEOREM.sample(n, streams(100 + s, 1)[0], sampler)
            fail = (U[:, 0] < 0.2) & (U[:, 3] < 0.1)  # measure 0.2 * 0.1 = 0.02
            k = int(fail.sum())
            assert abs(k / n - p) <= 4 * np.sqrt(p * (1 - p) / n), (sampler, s, k)
            assert upper_bound(k, n) >= p


def test_real_verdict_and_bound_do_not_depend_on_the_sampler(tmp_path):
    """global-stability on 256 initial states per sampler: the same verdict, and failure
    fractions that differ by less than their statistical spread (4 sigma of the binomial
    difference; Sobol's spread is at most that)."""
    from verify.claims import PROFILES, run_claims

    res = {}
    for sampler in ("sobol", "uniform"):
        prof = replace(PROFILES["quick"], mc={**PROFILES["quick"].mc, "global": 256}, sampler=sampler)
        rows, _ = run_claims(["global-stability"], prof, out_dir=tmp_path / sampler, figures=False)
        (row,) = rows
        (sp,) = row["bounds"]["spaces"]
        assert sp["sampler"] == sampler
        res[sampler] = (row["verdict"], sp["stated"]["failed"], sp["stated"]["n"])
    (v1, k1, n1), (v2, k2, n2) = res["sobol"], res["uniform"]
    assert v1 == v2
    p = (k1 + k2) / (n1 + n2)
    assert abs(k1 / n1 - k2 / n2) <= 4 * np.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))


# -- the failure regions ---------------------------------------------------------------------------


def test_tree_finds_a_planted_failure_box_and_its_measure(tmp_path):
    from verify import regions

    U = GLOBAL.sample(4000, streams(3, 1)[0], "uniform")
    names = [d.name for d in GLOBAL.dims]
    ja, jb = 0, len(names) - 1
    failed = (U[:, ja] < 0.3) & (U[:, jb] > 0.6)  # measure 0.12
    reg = regions.describe(GLOBAL, U, failed, [() for _ in U])
    assert reg["failures"] == failed.sum() and reg["samples"] == len(U)
    lo, hi = reg["failure_measure_ci95"]
    assert lo <= 0.12 <= hi
    assert set(reg["informative_coordinates"][:2]) == {names[ja], names[jb]}
    (box,) = reg["regions"]
    assert box["measure"] == pytest.approx(0.12, abs=0.01)
    assert box["failures"] == failed.sum() and box["failure_rate"] == 1.0
    assert len(box["conditions"]) == 2
    regions.plot(GLOBAL, U, failed, reg, tmp_path / "f.png", "planted box")
    assert (tmp_path / "f.png").stat().st_size > 1000


# -- the report ------------------------------------------------------------------------------------


def test_report_prints_the_bounds_it_computed(tmp_path):
    """A small run: each space's bound is the exact bound of its own counts, the counts add up to
    the sample, and claims.md prints them with the method named."""
    from verify.claims import PROFILES, run_claims
    from verify.report import document, write

    prof = replace(PROFILES["quick"], mc={**PROFILES["quick"].mc, "global": 64})
    rows, info = run_claims(["global-stability", "exp1-fault"], prof, out_dir=tmp_path, figures=True)
    doc = document(rows, info)
    write(doc, tmp_path)
    by = {c["id"]: c for c in json.loads((tmp_path / "claims.json").read_text())["claims"]}
    assert by["exp1-fault"]["bounds"] is None  # decided on the paper's scenario, not by sampling
    (sp,) = by["global-stability"]["bounds"]["spaces"]
    assert sp["stated"]["n"] + sp["undecided"] == sp["random_samples"] == 64
    assert sp["stated"]["upper_bound"] == upper_bound(sp["stated"]["failed"], sp["stated"]["n"])
    # every random sample that did not converge is a failure or undecided
    assert sp["stated"]["failed"] + sp["undecided"] == 64 - by["global-stability"]["details"]["converged"]
    md = (tmp_path / "claims.md").read_text()
    assert "Clopper-Pearson" in md and "log-uniform" in md and "rule of three" in md
    row = next(line for line in md.splitlines() if line.startswith("| `global-stability` | global"))
    assert f"| {sp['stated']['n']} | {sp['stated']['failed']} | {sp['stated']['upper_bound']:.2g} |" in row
    if sp["stated"]["failed"]:
        assert (tmp_path / sp["failure_region"]["figure"]).exists()
        assert sp["corpus_candidates"] and all(c["point"] is not None for c in sp["corpus_candidates"])


def test_region_measure_is_within_the_claims_population():
    """A claim about part of a space (here: a left or both-sided fault): a failure box on one of
    its two choices measures half of that population, not a third of the cube."""
    from verify import regions

    U = THEOREM.sample(4000, streams(4, 1)[0], "uniform")
    names = [d.name for d in THEOREM.dims]
    js, jk = names.index("sides"), names.index("k")
    ch = THEOREM.dims[js].choices
    pick = np.where(U[:, js] < 0.5, ch.index("left"), ch.index("both"))
    U[:, js] = (pick + 0.5) / len(ch)
    failed = (pick == ch.index("both")) & (U[:, jk] < 0.25)
    reg = regions.describe(THEOREM, U, failed, [() for _ in U], "a left or both-sided fault")
    (box,) = reg["regions"]
    assert box["measure"] == pytest.approx(0.5 * 0.25, abs=0.01)
    assert "sides in {both}" in box["conditions"]

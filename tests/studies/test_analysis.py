"""Analysis of a study's rows: the failure boundary, Sobol indices, quantiles."""

import math
import textwrap

import numpy as np
import pytest

from studies import analysis as A
from studies.spec import design, load_spec


def _spec(tmp_path, body):
    p = tmp_path / "a.toml"
    p.write_text(textwrap.dedent(body))
    return load_spec(p)


HEAD = """
question = "q"
[output]
metrics = ["tail_error_m_1", "steps"]
"""


def test_the_boundary_stump_finds_a_clean_threshold_and_counts_the_outliers():
    x = np.linspace(0.0, 1.0, 21)
    fail = x < 0.33
    e = A._stump(x, fail, log=False)
    assert e["direction"] == "fail below" and e["misclassified"] == 0
    assert e["bracket"] == [pytest.approx(0.3), pytest.approx(0.35)] and e["threshold"] == pytest.approx(0.325)
    fail2 = fail.copy()
    fail2[15] = True                       # one failure on the wrong side
    e2 = A._stump(x, fail2, log=False)
    assert e2["misclassified"] == 1 and e2["direction"] == "fail below"
    up = A._stump(x, x > 0.8, log=True)
    assert up["direction"] == "fail above" and up["threshold"] == pytest.approx(math.sqrt(0.8 * 0.85))
    assert A._stump(x, np.zeros(21, bool), False)["direction"] == "no failure"
    assert A._stump(x, np.ones(21, bool), False)["direction"] == "all fail"


def test_failure_boundary_per_group(tmp_path):
    sp = _spec(tmp_path, HEAD + """
[sampler]
kind = "grid"
[dimensions."fault_left.degree"]
low = 0.1
high = 1.0
points = 10
[dimensions."limits.i_max"]
values = [40.0, 80.0]
[failure]
metric = "tail_error_m_1"
above = 1.0e-3
[boundary]
along = "fault_left.degree"
by = ["limits.i_max"]
""")
    rows, _ = design(sp)
    for r in rows:   # a synthetic outcome: the bound is (20 / i_max)^2
        r.update(status="ok", steps=1, tail_error_m_1=0.01 if r["fault_left.degree"] < (20 / r["limits.i_max"]) ** 2 else 0.0)
    fb = A.failure_boundary(sp, rows)
    assert [e["limits.i_max"] for e in fb] == [40.0, 80.0]
    assert fb[0]["bracket"] == [pytest.approx(0.2), pytest.approx(0.3)] and fb[0]["misclassified"] == 0
    assert fb[1]["direction"] == "no failure"   # (20/80)^2 = 0.0625 < 0.1


def test_our_estimator_is_scipys_saltelli_2010():
    from scipy.stats import sobol_indices

    rng = np.random.default_rng(0)
    n, d = 256, 3
    a, b = rng.uniform(-np.pi, np.pi, (n, d)), rng.uniform(-np.pi, np.pi, (n, d))

    def ishigami(x):
        return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])

    fab = np.array([ishigami(np.where(np.arange(d) == i, b, a)) for i in range(d)])
    ref = sobol_indices(func={"f_A": ishigami(a)[None], "f_B": ishigami(b)[None], "f_AB": fab[:, None, :]}, n=n)
    first, total = A.saltelli_jansen(ishigami(a), ishigami(b), fab)
    np.testing.assert_allclose(first, np.ravel(ref.first_order), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(total, np.ravel(ref.total_order), rtol=1e-12, atol=1e-14)


def test_sobol_indices_of_a_known_function_through_the_study_design(tmp_path):
    sp = _spec(tmp_path, HEAD + """
[sampler]
kind = "sobol"
samples = 1024
seed = 9
[dimensions."gains.k"]
low = 0.0
high = 1.0
[dimensions."gains.c"]
low = 1.0
high = 2.0
[sobol]
metrics = ["tail_error_m_1"]
""".replace('low = 0.0\nhigh = 1.0', 'low = 1.0\nhigh = 2.0'))
    rows, blocks = design(sp)
    for r, blk in zip(rows, blocks):
        # y = k + 2 c with k, c ~ U(1, 2): variance shares 1/5 and 4/5, no interaction
        r.update(status="ok", block=blk, steps=1, tail_error_m_1=r["gains.k"] + 2 * r["gains.c"])
    rows[5]["tail_error_m_1"] = math.nan          # a failed run drops its base sample in every block
    s = A.sobol(sp, rows, bootstrap=50)["metrics"]["tail_error_m_1"]
    assert s["n_dropped"] == 1 and s["n_used"] == 1023
    assert s["first_order"]["gains.k"] == pytest.approx(0.2, abs=0.03)
    assert s["first_order"]["gains.c"] == pytest.approx(0.8, abs=0.03)
    assert s["total_order"]["gains.c"] == pytest.approx(0.8, abs=0.03)
    lo, hi = s["total_order_ci95"]["gains.k"]
    assert lo <= s["total_order"]["gains.k"] <= hi


def test_quantiles_skip_undefined_values():
    rows = [{"m": 1.0}, {"m": math.nan}, {"m": 3.0}]
    q = A.quantiles(rows, ["m"])["m"]
    assert q["n"] == 3 and q["n_finite"] == 2 and q["q50"] == 2.0 and q["q100"] == 3.0


from hypothesis import given, strategies as st  # noqa: E402


@given(st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=2, max_size=60, unique=True),
       st.floats(0.0, 1.0, allow_nan=False), st.booleans())
def test_the_stump_recovers_any_clean_threshold(xs, t, below):
    x = np.array(xs)
    fail = (x < t) if below else (x > t)
    e = A._stump(x, fail, log=False)
    assert e["misclassified"] == 0
    if 0 < fail.sum() < len(x):
        assert e["direction"] == ("fail below" if below else "fail above")
        pred = (x < e["threshold"]) if below else (x > e["threshold"])
        assert np.array_equal(pred, fail)
        assert len(e["ok_intervals"]) == 1


@given(st.floats(1e-6, 1e3), st.floats(1.0001, 1e4), st.lists(st.floats(0.0, 1.0, exclude_max=True), min_size=1, max_size=20))
def test_dimension_maps_the_unit_interval_into_its_range(low, ratio, us):
    from studies.spec import Dimension

    high = low * ratio
    for dist in ("uniform", "log-uniform"):
        d = Dimension(name="gains.k", low=low, high=high, distribution=dist)
        vals = d.from_unit(np.array(us))
        assert all(low * (1 - 1e-12) <= v <= high * (1 + 1e-12) for v in vals)

"""The integrator apart from any physics: problems with exact solutions.

One set of compiled hooks serves every problem (the problem id and its data travel in the
context), so the integrator is compiled once for this module. Errors are judged against the
tolerance they were asked for (scipy's ivp tests do the same): a global error of a few times
the local tolerance is right for these problems; much more would mean the step control is
broken, much less would mean the test cannot see it.
"""

import math

import numba as nb
import numpy as np
import pytest

from maglev import integrate as I
from maglev.kernelgen import _core_codegen

#: One worker runs this whole module (``--dist loadgroup``, pyproject.toml): its hooks compile the
#: integrator a second time, apart from the core's (cache=False: numba would not see an edit of
#: maglev/integrate.py in a cached copy), and two workers would each compile it. The group is the
#: largest unit of the run, handed out first: its compile overlaps the core's, which the other
#: worker's first test starts (tests/conftest.py).
pytestmark = pytest.mark.xdist_group("integrator")

# problem ids
DECAY, OSCILLATOR, STIFF, JUMP, FALL, BLOWUP, PROTHERO, GRAZE = range(8)


@nb.njit(cache=False)
def f(t, y, dy, c):
    prob = int(c[0][0])
    if prob == DECAY:
        dy[0] = -y[0]
    elif prob == GRAZE:  # x = cos 3t, and the event x + depth touches zero near t = pi / 3
        dy[0] = y[1]
        dy[1] = -9.0 * y[0]
    elif prob == OSCILLATOR:
        w = c[0][1]
        dy[0] = y[1]
        dy[1] = -w * w * y[0]
    elif prob == STIFF:
        # y1' = -y1 + y2 (slow), y2' = -1e4 (y2 - cos t) (fast, follows cos t)
        dy[0] = -y[0] + y[1]
        dy[1] = -1e4 * (y[1] - math.cos(t))
    elif prob == JUMP:
        # y' = 1 before t_jump, -2 after: decided on the segment's side (c[0][3] = segment time)
        dy[0] = 1.0 if c[0][3] < c[0][1] else -2.0
    elif prob == FALL:
        dy[0] = y[1]
        dy[1] = -9.81
    elif prob == PROTHERO:
        # Prothero-Robinson, y' = lam (y - sin t) + cos t, y = sin t from 0 (lam = c[0][1]), and
        # a slow state z' = y, z = 1 - cos t: long stiff steps on a smooth exact solution
        dy[0] = c[0][1] * (y[0] - math.sin(t)) + math.cos(t)
        dy[1] = y[0]
    else:
        dy[0] = y[0] * y[0]


@nb.njit(cache=False)
def seg(t, y, c):
    d = c[0]
    b = d[2]  # t_end
    if int(d[0]) == JUMP and t < d[1]:
        b = d[1]
    d[3] = 0.5 * (t + b)
    return b


@nb.njit(cache=False)
def events(t, y, c, g):
    prob = int(c[0][0])
    g[0] = y[0] if prob == FALL else y[0] + c[0][1] if prob == GRAZE else 1.0


@nb.njit(cache=False)
def event_rates(t, y, dy, c, gd):
    gd[0] = dy[0] if int(c[0][0]) in (FALL, GRAZE) else 0.0


@nb.njit(cache=False)
def on_event(k, t, y, c):
    return 7


@nb.njit(cache=False)
def observe(kind, t0, h, t_stop, y0, y1, K, n, c):
    # record every step's end and the dense output at its middle
    log = c[1]
    i = int(log[0, 0]) + 1
    if i < log.shape[0]:
        log[i, 0] = t_stop
        log[i, 1] = y1[0]
        out = np.zeros(I.NMAX)
        I.dense(kind, 0.5, h, y0, y1, K, n, out)
        log[i, 2] = t0 + 0.5 * h
        log[i, 3] = out[0]
        log[0, 0] = i
    return 0


@nb.njit(cache=False)
def halted(c):
    return 0


@nb.njit(cache=False)
def _run(data, y, atol, opt, stats, log):
    return I.solve(f, seg, events, event_rates, on_event, observe, halted, (data, log), y, 0.0, atol, opt, stats)


@nb.njit(cache=False)
def _run_bdf(data, y, atol, opt, stats, log):
    return I.solve_bdf(f, seg, events, event_rates, on_event, observe, halted, (data, log), y, 0.0, atol, opt,
                       stats)


def run(problem, y0, t_end, method="auto", rtol=1e-8, atol=1e-12, n_events=0, max_steps=10**7, dt=0.0,
        extra=0.0):
    n = len(y0)
    data = np.array([problem, extra, t_end, 0.0])
    y = np.zeros(I.NMAX)
    y[:n] = y0
    at = np.full(I.NMAX, atol)
    opt = I.new_options(I.METHODS.index(method), rtol, max_steps, dt, n, n_events, t_end)
    stats = I.new_stats()
    log = np.zeros((200_000, 4))
    with _core_codegen:  # compiled as the core compiles the integrator (maglev/kernelgen.py)
        status = (_run_bdf if method == "bdf" else _run)(data, y, at, opt, stats, log)
    k = int(log[0, 0])
    return status, y[:n].copy(), stats, log[1:k + 1]


@pytest.mark.parametrize("method", ["tsit5", "rodas4", "auto", "bdf"])
@pytest.mark.parametrize("rtol", [1e-6, 1e-8, 1e-10])
def test_decay_meets_the_tolerance_it_was_asked_for(method, rtol):
    status, y, stats, _ = run(DECAY, [1.0], 5.0, method, rtol, atol=rtol * 1e-3)
    assert status == I.STATUS_OK
    err = abs(y[0] - math.exp(-5.0)) / (rtol * math.exp(-5.0))
    # a multistep method's global error grows faster with the number of steps: scipy's BDF
    # itself ends 57 x rtol off at rtol 1e-10 here (test_bdf_is_scipys_bdf)
    assert err < (100.0 if method == "bdf" else 50.0), f"global error {err:.3g} x tolerance"
    assert stats[0]["accepted"] > 3


@pytest.mark.parametrize("method", ["tsit5", "rodas4", "auto", "bdf"])
def test_oscillator_error_falls_with_the_tolerance(method):
    errs = []
    for rtol in (1e-6, 1e-9):
        status, y, _, _ = run(OSCILLATOR, [1.0, 0.0], 10.0, method, rtol, atol=rtol * 1e-2, extra=3.0)
        assert status == I.STATUS_OK
        errs.append(abs(y[0] - math.cos(30.0)))
    assert errs[1] < errs[0] / 100.0, errs
    assert errs[1] < 1e-7


def test_dense_output_is_accurate_between_steps():
    _, _, _, log = run(OSCILLATOR, [1.0, 0.0], 10.0, "tsit5", 1e-9, atol=1e-11, extra=3.0)
    tm, ym = log[:, 2], log[:, 3]
    assert np.max(np.abs(ym - np.cos(3.0 * tm))) < 1e-7


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_the_rodas4_dense_output_is_accurate_inside_long_stiff_steps(rtol):
    status, y, stats, log = run(PROTHERO, [0.0, 0.0], 10.0, "rodas4", rtol, atol=rtol * 1e-2,
                                extra=-1e6)
    assert status == I.STATUS_OK
    assert 10.0 / stats[0]["accepted"] * 1e6 > 1e3  # the stiff regime: h |lambda| >> 1
    tm, ym = log[:, 2], log[:, 3]
    # mid-step values of the interpolant against the exact solution (linear interpolation would
    # be off by h^2/8 |y''| ~ 1e-5 here)
    assert np.max(np.abs(ym - np.sin(tm))) < 5.0 * rtol
    assert abs(y[1] - (1.0 - math.cos(10.0))) < 5.0 * rtol


@pytest.mark.parametrize("rtol", [1e-6, 1e-9])
def test_bdf_reuses_its_jacobian_and_its_dense_output_stays_on_the_solution(rtol):
    """Prothero-Robinson at lambda = -1e6: a long stiff run on a smooth solution, BDF's case.
    The Jacobian is constant, so one evaluation must serve the whole run (a method that
    recomputed it per step, as Rodas4 does, would show one per step), the steps are long, the
    answer and the interpolant between the steps meet the tolerance."""
    status, y, stats, log = run(PROTHERO, [0.0, 0.0], 10.0, "bdf", rtol, atol=rtol * 1e-2, extra=-1e6)
    st = stats[0]
    assert status == I.STATUS_OK
    assert st["njev"] == 1, st
    assert st["stiff_steps"] == st["accepted"] > 0
    assert 10.0 / st["accepted"] * 1e6 > 1e3  # the stiff regime: h |lambda| >> 1
    tm, ym = log[:, 2], log[:, 3]
    assert np.max(np.abs(ym - np.sin(tm))) < 20.0 * rtol
    # the slow integral state accumulates the multistep method's global error: scipy's BDF ends
    # 2.72e-8 off at rtol 1e-9 too (27 x rtol), the same digits as this port
    assert abs(y[1] - (1.0 - math.cos(10.0))) < 50.0 * rtol


def _scipy_bdf():
    """scipy's BDF with the port's corrector tolerance (maglev.integrate.BDF_NEWTON_TOL; scipy's
    own is min(0.03, sqrt(rtol)), an attribute its step reads)."""
    from scipy.integrate import BDF

    class PortBDF(BDF):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.newton_tol = max(10.0 * np.finfo(float).eps / self.rtol, I.BDF_NEWTON_TOL)

    return PortBDF


@pytest.mark.parametrize("rtol", [1e-6, 1e-10])
@pytest.mark.parametrize("problem, y0, rhs", [(DECAY, -1.0, None), (BLOWUP, -1.0, "square")])
def test_bdf_is_scipys_bdf(rtol, problem, y0, rhs):
    """The port follows scipy's ``_ivp/bdf.py`` step for step (same predictor, corrector,
    error estimate, step and order policy), with its corrector tolerance set to the port's: on
    y' = -y and on y' = y^2 from -1 (y = -1 / (1 + t): the Jacobian moves, so the simplified
    Newton iteration and its stopping test decide the steps) both take the same steps to the
    same answer, up to rounding. (scipy starts from the same Hairer initial step at order 1.)"""
    from scipy.integrate import solve_ivp

    status, y, stats, _ = run(problem, [y0], 5.0, "bdf", rtol, atol=rtol * 1e-3)
    fun = (lambda t, x: x * x) if rhs == "square" else (lambda t, x: -x)
    ref = solve_ivp(fun, (0.0, 5.0), [y0], method=_scipy_bdf(), rtol=rtol, atol=rtol * 1e-3)
    assert status == I.STATUS_OK
    assert stats[0]["accepted"] == len(ref.t) - 1
    assert y[0] == pytest.approx(ref.y[0, -1], rel=1e-9 * (rtol / 1e-10) + 1e-12)


def test_the_driver_without_bdf_refuses_it_and_the_one_with_it_runs_the_others_alike():
    # solve is compiled without BDF (numba prunes it): asked for bdf it says so, it does not
    # quietly run Tsit5; solve_bdf runs the other methods step for step as solve does
    data = np.array([DECAY, 0.0, 1.0, 0.0])
    y = np.zeros(I.NMAX)
    y[0] = 1.0
    at = np.full(I.NMAX, 1e-12)
    opt = I.new_options(I.METHOD_BDF, 1e-8, 10**6, 0.0, 1, 0, 1.0)
    with pytest.raises(ValueError, match="solve_bdf"):
        _run(data, y, at, opt, I.new_stats(), np.zeros((10, 4)))
    for method in ("tsit5", "auto", "rodas4"):
        opt = I.new_options(I.METHODS.index(method), 1e-8, 10**6, 0.0, 1, 0, 1.0)
        ya, yb = y.copy(), y.copy()
        sa, sb = I.new_stats(), I.new_stats()
        _run(data, ya, at, opt, sa, np.zeros((10, 4)))
        _run_bdf(data, yb, at, opt, sb, np.zeros((10, 4)))
        assert ya[0] == yb[0] and sa[0]["accepted"] == sb[0]["accepted"], method


def test_bdf_restarts_at_a_breakpoint_and_lands_on_it():
    t_jump = 0.3141592653589793
    status, y, stats, log = run(JUMP, [0.0], 1.0, "bdf", 1e-8, atol=1e-12, extra=t_jump)
    assert status == I.STATUS_OK
    assert t_jump in log[:, 0]
    assert y[0] == pytest.approx(t_jump - 2.0 * (1.0 - t_jump), abs=1e-10)


@nb.njit(cache=False)
def _dense_error(data, y, yn, K, h, atol, rtol):
    N = I.NMAX
    W = np.zeros(N * N)
    W[0] = 1.0 / (I.R_GAMMA * h) + 1.0  # W = I/(h gamma) - J for y' = -y, LU of a 1x1
    piv = np.zeros(N, dtype=np.int64)
    log = np.zeros((2, 4))
    return I._rodas4_dense_error(f, (data, log), 0.0, h, y, yn, K, W, piv, np.zeros(N), np.zeros(N),
                                 np.zeros(N), atol, rtol, 1)


def test_the_interpolant_check_rejects_a_non_finite_interpolant():
    data = np.array([DECAY, 0.0, 1.0, 0.0])
    y, yn, K = np.zeros(I.NMAX), np.zeros(I.NMAX), np.zeros(7 * I.NMAX)
    y[0], yn[0] = 1.0, math.exp(-0.1)
    atol = np.full(I.NMAX, 1e-10)
    assert math.isfinite(_dense_error(data, y, yn, K, 0.1, atol, 1e-8))
    K[I.NMAX] = math.nan  # D2 of the interpolant
    assert _dense_error(data, y, yn, K, 0.1, atol, 1e-8) == math.inf


def test_a_stiff_system_switches_to_rodas4_and_takes_far_fewer_steps():
    exact_slow = None
    res = {m: run(STIFF, [0.0, 1.0], 20.0, m, 1e-7, atol=1e-10) for m in ("tsit5", "auto", "rodas4")}
    for m, (status, y, stats, _) in res.items():
        assert status == I.STATUS_OK, m
        # particular solution of the slow state: y1 -> (cos t + sin t)/2 for large t (y2 ~ cos t)
        exact_slow = 0.5 * (math.cos(20.0) + math.sin(20.0))
        assert abs(y[0] - exact_slow) < 1e-4, (m, y[0], exact_slow)
    steps = {m: r[2][0]["accepted"] for m, r in res.items()}
    assert res["auto"][2][0]["switches"] >= 1 and res["auto"][2][0]["stiff_steps"] > 0
    assert steps["auto"] < steps["tsit5"] / 10, steps
    assert res["tsit5"][2][0]["stiff_steps"] == 0


def test_the_integrator_stops_exactly_at_a_breakpoint():
    t_jump = 0.3141592653589793
    status, y, _, log = run(JUMP, [0.0], 1.0, "tsit5", 1e-8, atol=1e-12, extra=t_jump)
    assert status == I.STATUS_OK
    assert t_jump in log[:, 0]  # a step ends on it, bit for bit
    assert y[0] == pytest.approx(t_jump - 2.0 * (1.0 - t_jump), abs=1e-12)


def test_an_event_is_located_on_the_dense_output():
    # a body dropped from 1 m reaches 0 at sqrt(2/9.81) s
    status, y, stats, log = run(FALL, [1.0, 0.0], 2.0, "tsit5", 1e-8, atol=1e-12, n_events=1)
    assert status == 7
    t_hit = math.sqrt(2.0 / 9.81)
    assert stats[0]["t"] == pytest.approx(t_hit, abs=1e-9)
    assert stats[0]["t"] <= t_hit + 1e-12  # the located time is on the g > 0 side
    assert y[0] >= 0.0 and y[0] < 1e-9
    assert log[-1, 0] == stats[0]["t"]  # the last observation stops at the event


@pytest.mark.parametrize("method", ["tsit5", "rodas4", "rk4", "bdf"])
def test_a_graze_inside_one_step_is_an_event(method):
    """x = cos 3t dips below -0.99999 for 3 ms around t = pi / 3, inside one step: the event
    function x + 0.99999 is positive at both ends of that step. The sign test alone stepped over
    it (the kernel's gap touched min_gap and turned back within a step: a run ended 'ok' with a
    min gap of 0.4994 mm against 0.5, found by a hostile look at the deep profile's samples)."""
    depth = 0.99999
    kw = {"dt": 0.05} if method == "rk4" else {}
    # BDF's global error at 1e-6 (~10 x rtol) alone moves the crossing by 5e-5 s at dx/dt = 0.013:
    # it is asked for the accuracy that the one-step methods give at 1e-6
    rtol = 1e-8 if method == "bdf" else 1e-6
    status, y, stats, log = run(GRAZE, [1.0, 0.0], 2.0, method, rtol, atol=1e-9, n_events=1, extra=depth, **kw)
    t_hit = (math.pi - math.acos(depth)) / 3.0  # the first time cos 3t = -depth
    assert status == 7, (status, stats[0]["t"])
    # the first crossing, not the turning point 1.5 ms later (the crossing's time is as accurate
    # as x is: dx/dt is only 0.013 there, so rtol 1e-6 moves it by microseconds)
    assert stats[0]["t"] == pytest.approx(t_hit, abs=2e-4 if method == "rk4" else 2e-5)
    assert stats[0]["t"] < math.pi / 3.0 - 1e-3
    assert 0.0 <= y[0] + depth < 1e-10  # at the surface, on the g > 0 side
    # the sign test alone could not have seen it: no accepted step ended below -depth
    assert all(x > -depth for x in log[:-1, 1])


def test_no_graze_is_invented_where_the_function_stays_positive():
    # the same motion, the event surface a hair below the turning point: no event
    status, _, stats, _ = run(GRAZE, [1.0, 0.0], 2.0, "tsit5", 1e-6, atol=1e-9, n_events=1, extra=1.00001)
    assert status == I.STATUS_OK and stats[0]["t"] == 2.0


def test_budgets_end_a_run_with_a_status_not_an_exception():
    status, _, stats, _ = run(DECAY, [1.0], 100.0, "tsit5", 1e-10, atol=1e-14, max_steps=20)
    assert status == I.STATUS_STEP_LIMIT and stats[0]["accepted"] + stats[0]["rejected"] == 20
    # y' = y^2 from 1 blows up at t = 1: the step shrinks below its floor (or the state turns inf)
    status, y, stats, _ = run(BLOWUP, [1.0], 2.0, "tsit5", 1e-8)
    assert status in (I.STATUS_STEP_LIMIT, I.STATUS_DIVERGED)
    assert stats[0]["t"] < 1.0 + 1e-6


def test_rk4_is_fixed_step_and_stops_at_breakpoints_too():
    t_jump = 0.3141592653589793
    status, y, stats, log = run(JUMP, [0.0], 1.0, "rk4", dt=0.01, extra=t_jump)
    assert status == I.STATUS_OK and stats[0]["rejected"] == 0
    assert t_jump in log[:, 0]
    assert y[0] == pytest.approx(t_jump - 2.0 * (1.0 - t_jump), abs=1e-12)


#: Found by ``maglev-ftc verify --profile deep`` (2026-12-14; theorem-space sample 39474, a
#: lyapunov-decrease candidate the oracle rejected): after the right actuator's 0.012 % fault at
#: 4.85 s, ``auto`` switches to Rodas4, whose steps grow to seconds. The step ends were right, but
#: the cubic Hermite dense output used then inside such a step was not: between the ends v2 read
#: 0.026 m/s while z2 stayed on target, zeta_hat2 231.572 instead of 231.610, and V of eq (23)
#: "rose" by 3.4e-4. Rodas4's own interpolant alone was not enough (zeta_hat2 bowed by 0.03 kg
#: over one 15-s step); what fixed it is that interpolant plus an estimate of its error inside
#: the step, in the step's own acceptance test (maglev.integrate._rodas4_dense_error).
_RODAS_POINT = {"sides": "right", "varpi_left": 0.12140486621933406, "varpi_right": 0.9998813246306197,
                "fault_time": 4.8538396041840315, "m1_scale": 1.2486010884208516, "m2_scale": 0.6616655905165552,
                "load_scale": 1.9821659216935041, "ks_scale": 0.12311669048268378, "k": 397.333392406063,
                "c": 173.63382430422732, "lam": 24190.164244712214, "reference": "liftoff",
                "target": 0.012200182639062404, "liftoff_duration": 0.6488319060894158,
                "amplitude": 0.0010788102736696602, "omega": 2.9819205439656162}


# bdf through the kernel compiles its second entry, run_bdf (~55 CPU-s on a cold cache): slow;
# the routing itself is checked without it (tests/maglev/test_kernelgen.py)
@pytest.mark.parametrize("method", ["rodas4", "auto", pytest.param("bdf", marks=pytest.mark.slow)])
def test_the_stiff_steps_keep_every_state_on_the_trajectory(method):
    import numpy as np

    from maglev.oracle import oracle
    from maglev.simulate import simulate
    from verify.corpus import unit_point
    from verify.space import SPACES

    S = SPACES["theorem"]
    sc = S.scenario(unit_point(S, _RODAS_POINT))
    res = simulate(sc.with_updates({"solver.method": method}), record=True)
    assert res.flat["stiff_steps"] > 0
    # inside the long steps after the fault, against the scipy oracle (LSODA, rtol 1e-11)
    tt = np.arange(5.0, 20.0, 0.37)
    ref = oracle(sc, tt)
    t = res.signals["t"]
    for name, tol in (("z2", 1e-9), ("v2", 1e-9), ("zeta_hat2", 1e-6)):
        err = np.max(np.abs(np.interp(tt, t, res.signals[name]) - ref[name]))
        assert err < tol, (name, err)
    assert res.flat["v_max_increase"] < 1e-12

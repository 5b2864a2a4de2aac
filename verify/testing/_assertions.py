"""Assertions with the suite's own tolerances and premises, and what a failure reports.

Each ``assert_*`` takes a :class:`maglev.simulate.SimulationResult` (``simulate(sc,
record=False)`` is enough: they read the metrics, not the signals) or a
:class:`maglev.params.Scenario` (simulated here), returns the flat metric dict it decided on, and
on failure raises :class:`Counterexample`, an ``AssertionError`` whose message carries

* what failed, with the numbers and the tolerance (from :mod:`verify.tolerances`, where each is
  justified);
* the scipy oracle's verdict on the same scenario (:mod:`verify.confirm`: the failure must show
  in the oracle's own states and the two trajectories must agree to ``CONFIRM_GAP_M`` in gap and
  ``CONFIRM_EVENT_S`` in event time). Inside a hypothesis test the oracle runs once, on the
  minimal example hypothesis replays at the end, not on every example it tries while shrinking;
* the departures from the nearest of the paper's four experiments, as ``--set`` names;
* the ``maglev-ftc simulate ...`` command that reproduces the run.

The decision rules are the claims' (``verify/decision.py``): "the error tends to 0" is max |e_j|
over the last ``solver.tail_window`` at most ``TOL_ERROR_M`` (plus ``NOISE_SIGMAS`` noise
standard deviations with sensor noise); a run above it is re-run over ``EXTENDED_FACTOR`` times
its horizon, and over ``LONG_FACTOR`` times where its error fell but by less than half, and
passes where it converged there, its error at least halved, or its recorded signals classify it
``converging`` (:mod:`maglev.asymptotic`; the theorem states no rate: only a persistent or
diverging run fails).
"""

from __future__ import annotations

import functools
import math
from typing import Any, Callable

from maglev.asymptotic import classify_scenario
from maglev.experiments import experiment
from maglev.params import Scenario
from maglev.simulate import SimulationResult, simulate

from .. import checks as C
from .. import tolerances as T
from ..claims import FEASIBLE, IN_GAP
from ..commands import command
from ..confirm import confirm, public

_EXPERIMENTS = ((1, 1), (1, 2), (2, 1), (2, 2))

#: What each physical stop of a run (verify/checks.py: PHYSICAL_STOPS) means, in words.
_STOP_WORDS = {"contact": "a magnet hit the track", "drop": "a magnet fell back onto its skids",
               "no-liftoff": "a magnet never lifted off its skids", "diverged": "the state blew up",
               "law-nonfinite": "the law returned a command or state rate that was not finite",
               "law-error": "the law's code raised (an exception, an index out of bounds)"}


# ---------------------------------------------------------------------------------------------
# Reporting
# ---------------------------------------------------------------------------------------------


def reproduce_command(scenario: Scenario) -> str:
    """The ``maglev-ftc simulate ...`` command that re-runs ``scenario`` exactly (floats are
    written so that they parse back to the same bits)."""
    return command(scenario)


def departures_from_paper(scenario: Scenario) -> tuple[str, dict[str, Any]]:
    """The nearest of the paper's four experiments (Section 5: Experiment 1 or 2, case 1 without
    fault or case 2 with varpi_1 = 0.5 at 5 s, each with ``scenario``'s control law at its
    default parameters) and the parameters where ``scenario`` differs from it, by dotted name."""
    here = scenario.to_dict()
    best: tuple[str, dict[str, Any]] | None = None
    for label, ref in _experiments(scenario.controller):
        # a law registered after the experiments were cached adds its section to to_dict(): not a
        # departure of this scenario (its own law's keys are in ref)
        diff = {k: v for k, v in here.items() if k in ref and ref[k] != v}
        if best is None or len(diff) < len(best[1]):
            best = (label, diff)
    assert best is not None
    return best


@functools.lru_cache(maxsize=16)
def _experiments(controller: str) -> tuple[tuple[str, dict[str, Any]], ...]:
    return tuple((f"Experiment {n}, case {c}", experiment(n, c, controller, passive_gains="lmi").to_dict())
                 for n, c in _EXPERIMENTS)


def _fmt_value(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)


class _Failure(AssertionError):
    """What :class:`Counterexample` and :class:`UnconfirmedFailure` share: the failed check,
    the scenario, the oracle's comparison and the report."""

    def __init__(self, check: str, summary: str, scenario: Scenario, kind: str,
                 comparison: dict[str, Any] | None = None, deferred: bool = False):
        super().__init__(f"{check}: {summary}")
        self.check = check
        self.summary = summary
        self.kind = kind
        self.scenario = scenario
        self.comparison = comparison
        self.confirmed = None if comparison is None else bool(comparison["confirmed"])
        self.deferred = deferred

    @functools.cached_property
    def command(self) -> str:
        return reproduce_command(self.scenario)

    @functools.cached_property
    def _departures(self) -> tuple[str, dict[str, Any]]:
        return departures_from_paper(self.scenario)

    @property
    def paper_scenario(self) -> str:
        return self._departures[0]

    @property
    def departures(self) -> dict[str, Any]:
        return self._departures[1]

    def _oracle_line(self) -> str:
        c = self.comparison
        if c is None:
            return ("oracle: not run yet (hypothesis is still searching; it confirms the minimal example "
                    "when it replays it)" if self.deferred else "oracle: not asked (confirm=False)")
        o = c["oracle"]
        agree = (f"gaps agree to {c['max_gap_distance_m']:.2g} m within {T.CONFIRM_SHIFT_S:g} s (<= {T.CONFIRM_GAP_M:g} m)"
                 + (f", end times to {c['event_time_difference_s']:.2g} s (<= {T.CONFIRM_EVENT_S:g} s)"
                    if math.isfinite(c["event_time_difference_s"]) else ""))
        what = f"{o['method']}: status {o['status']} at t = {o['t_end_s']:.6g} s"
        if self.kind == "not-converged" and math.isfinite(o["tail_error_m"]):
            what += f", tail error {o['tail_error_m']:.3g} m"
        if c["confirmed"]:
            return f"oracle: confirmed ({what}; {agree})"
        if not c["trajectories_agree"]:
            line = (f"oracle: NOT confirmed: kernel and oracle disagree ({what}; largest gap distance "
                    f"{c['max_gap_distance_m']:.2g} m within {T.CONFIRM_SHIFT_S:g} s, limit {T.CONFIRM_GAP_M:g} m, kernel status "
                    f"{c['kernel']['status']}): the failure may be the integration's, not the law's, and the "
                    "suite would not report it as a counterexample")
            if c.get("oracle_shows_failure"):
                line += ("; but the oracle's own run fails the same way: an unstable closed loop separates any two "
                         "integrations of it, so look at the law first")
            return line
        return (f"oracle: NOT confirmed: the trajectories agree ({agree}) but the oracle's own states do not "
                f"show the failure ({what})")

    @functools.cached_property
    def message(self) -> str:
        """The full report: what failed, the oracle's verdict, departures, command."""
        deps = ", ".join(f"{k}={_fmt_value(v)}" for k, v in self.departures.items())
        return "\n".join([
            f"{self.check}: {self.summary}",
            self._oracle_line(),
            (f"departures from the paper's {self.paper_scenario}: {deps}" if deps
             else f"no departures from the paper's {self.paper_scenario}"),
            f"reproduce: {self.command}",
        ])

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):  # picklable (pytest-xdist ships failures between processes)
        return (_rebuild, (type(self).__name__, self.check, self.summary, self.scenario.to_dict(), self.kind,
                           self.comparison, self.deferred))


class Counterexample(_Failure):
    """A scenario that violates what an ``assert_*`` helper checks, and that the suite would
    report as a counterexample: the scipy oracle confirms it (``confirmed`` True), or the oracle
    was not asked (``confirm=False``: None) or not yet (hypothesis still searching: None,
    ``deferred``).

    Attributes: ``check`` (the helper's name), ``summary`` (what failed, with numbers),
    ``kind`` (the oracle check applied: one of :data:`verify.confirm.KINDS`), ``scenario``,
    ``command`` (the reproducing ``maglev-ftc simulate`` command), ``paper_scenario`` and
    ``departures`` (see :func:`departures_from_paper`), ``confirmed`` and ``comparison`` (the
    oracle's numbers, JSON-ready, or None). The message is composed when it is first read
    (hypothesis raises many of these while it shrinks and shows one).
    """


class UnconfirmedFailure(_Failure):
    """The kernel's run fails the check but the oracle does not confirm it (``confirmed`` is
    False): either the two integrators' trajectories disagree (``comparison["trajectories_agree"]``
    False: the failure may be the integration's, not the law's) or they agree and the oracle's own
    states do not show the failure (a tolerance below what the integrators resolve). The suite
    would not report it as a counterexample; it is still a test failure, to be looked at, not a
    finding about the law. Same attributes as :class:`Counterexample`; not a subclass of it, so
    ``pytest.raises(Counterexample)`` does not catch it."""


def _rebuild(cls, check, summary, params, kind, comparison, deferred):
    return {"Counterexample": Counterexample, "UnconfirmedFailure": UnconfirmedFailure}[cls](
        check, summary, Scenario.from_dict(params), kind, comparison, deferred)


def confirm_failure(result: SimulationResult | Scenario, kind: str) -> dict[str, Any]:
    """Re-run a scenario with the scipy oracle and compare (:func:`verify.confirm.confirm`):
    ``kind`` is the failure to look for, one of ``stop``, ``not-converged``, ``infeasible``,
    ``v-increase``, ``metric`` (the trajectories' agreement only). Returns the JSON-ready
    comparison: both runs' numbers, ``max_gap_difference_m``, ``event_time_difference_s``,
    ``trajectories_agree``, ``oracle_shows_failure`` and ``confirmed``."""
    sc = result.scenario if isinstance(result, SimulationResult) else result
    return public(confirm(sc, kind))


def _in_search() -> bool:
    """Is hypothesis generating or shrinking examples (rather than replaying the minimal one)?"""
    from hypothesis import currently_in_test_context

    if not currently_in_test_context():
        return False
    from hypothesis.control import current_build_context

    return not current_build_context().is_final


def _counterexample(check: str, summary: str, sc: Scenario, kind: str, confirm_it: bool,
                    shows: Callable[[dict], bool] | None = None) -> _Failure:
    """The failure to raise: a :class:`Counterexample` confirmed by the oracle now, or not asked
    (``confirm_it`` False, or hypothesis still searching); an :class:`UnconfirmedFailure` when the
    oracle was asked and does not confirm it. ``shows`` replaces :func:`verify.confirm.confirm`'s
    test of whether the oracle's states show the failure (a tolerance of the caller's own)."""
    if not confirm_it:
        return Counterexample(check, summary, sc, kind)
    if _in_search():
        return Counterexample(check, summary, sc, kind, deferred=True)
    c = confirm(sc, kind, shows=shows)
    cls = Counterexample if c["confirmed"] else UnconfirmedFailure
    return cls(check, summary, c["_scenario"], kind, public(c))


def _undecided(check: str, m: dict, sc: Scenario) -> None:
    """A run that hit the integrator's step or wall-clock budget decides nothing (verify counts it apart)."""
    budget = {"step-limit": f"solver.max_steps = {sc.solver.max_steps}",
              "wall-limit": f"solver.max_wall_s = {sc.solver.max_wall_s:g} s"}.get(m["status"])
    if budget is not None:
        raise AssertionError(
            f"{check}: undecided: the integrator hit {budget} at t = "
            f"{m['t_event']:.6g} s, before the horizon; neither a pass nor a counterexample\n"
            f"reproduce: {reproduce_command(sc)}")


def _reject(reason: str) -> None:
    """Drop an example whose run violates a premise: hypothesis rejects it, pytest skips it."""
    from hypothesis import currently_in_test_context, reject

    if currently_in_test_context():
        reject()
    import pytest

    pytest.skip(f"premise violated: {reason}")


def _as_result(result: SimulationResult | Scenario) -> SimulationResult:
    if isinstance(result, SimulationResult):
        return result
    if isinstance(result, Scenario):
        return simulate(result, record=False)
    raise TypeError(f"expected a maglev SimulationResult or Scenario, got {type(result).__name__}")


# ---------------------------------------------------------------------------------------------
# Premises
# ---------------------------------------------------------------------------------------------


def violated_premises(result: SimulationResult | Scenario) -> list[str]:
    """The implicit premises of Theorem 1 that a run violates (empty: it meets both):
    :data:`FEASIBLE` (the law's square root had a real value throughout) and :data:`IN_GAP`
    (the run did not stop at the track, on the skids, or by blowing up)."""
    m = _as_result(result).flat
    return ([FEASIBLE] if C.infeasible(m) else []) + ([IN_GAP] if C.stopped(m) else [])


def assume_premises(result: SimulationResult | Scenario, *, feasible: bool = True, in_gap: bool = True) -> bool:
    """Reject an example whose run violates an implicit premise of Theorem 1 (hypothesis:
    ``reject()``, so it does not count as an example; a plain test is skipped with the reason).
    This is how the claims separate "holds-under-premises" from "falsified". Returns True."""
    bad = [p for p in violated_premises(result) if (p == FEASIBLE and feasible) or (p == IN_GAP and in_gap)]
    if bad:
        _reject("; ".join(bad))
    return True


# ---------------------------------------------------------------------------------------------
# Convergence (eq 22)
# ---------------------------------------------------------------------------------------------


def default_tolerance(scenario: Scenario) -> float:
    """The suite's "-> 0" for a scenario [m]: TOL_ERROR_M, plus NOISE_SIGMAS standard deviations
    of the gap-sensor noise when there is any (the law cannot remove the noise it feeds back)."""
    return T.TOL_ERROR_M + T.NOISE_SIGMAS * scenario.sensor.noise_std


def _longer(sc: Scenario, factor: float) -> Scenario:
    return sc.with_updates({"solver.t_end": factor * sc.solver.t_end})


def _converged(m: dict, tol: float) -> bool:
    return m["status"] == "ok" and C.tail_error(m) <= tol


def _flat(sc: Scenario) -> dict:
    return simulate(sc, record=False).flat


def _decide(sc: Scenario, m: dict, tol: float, extend: bool,
            run: Callable[[Scenario], dict] = _flat) -> tuple[bool, dict, Scenario, float]:
    """The claims' convergence rule (verify/decision.py: limit_of_run) at
    tolerance ``tol``: (converged, the deciding metrics, the deciding scenario, horizon factor).
    ``run`` simulates the longer re-runs (the bench records them through it)."""
    if _converged(m, tol) or m["status"] != "ok" or not extend:
        return _converged(m, tol), m, sc, 1.0
    sc4 = _longer(sc, T.EXTENDED_FACTOR)
    m4 = run(sc4)
    if _converged(m4, tol):
        return True, m4, sc4, T.EXTENDED_FACTOR
    tail0 = C.tail_error(m)
    md, scd, factor = m4, sc4, T.EXTENDED_FACTOR
    if not C.stopped(m4) and T.SLOW_DECAY * tail0 < C.tail_error(m4) < tail0:
        scd = _longer(sc, T.LONG_FACTOR)
        md, factor = run(scd), T.LONG_FACTOR
        if _converged(md, tol):
            return True, md, scd, factor
    still_decaying = md["status"] == "ok" and C.tail_error(md) <= T.SLOW_DECAY * tail0
    if not still_decaying and md["status"] == "ok":
        # neither converged nor halved: the run's asymptotic class decides (a slow run holds)
        still_decaying = classify_scenario(scd, tol)[0].kind in ("converged", "converging")
    return still_decaying, md, scd, factor


def _check_tol(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return value


def _convergence(check: str, res: SimulationResult, tol: float | None, extend: bool, confirm_it: bool,
                 premises: bool) -> tuple[dict, Scenario]:
    """Decide eq (22) on ``res``; return (the deciding metrics, their scenario), or reject the
    example (``premises``), or raise the counterexample in ``check``'s name."""
    sc = res.scenario
    tol = default_tolerance(sc) if tol is None else _check_tol("tol", tol)
    m = res.flat
    ok, md, scd, factor = _decide(sc, m, tol, extend)
    if ok:
        return md, scd
    _undecided(check, md, scd)
    violated = ([FEASIBLE] if (C.infeasible(m) or C.infeasible(md)) else []) + ([IN_GAP] if C.stopped(md) else [])
    if premises and violated:
        _reject("; ".join(violated))
    where = f" over {factor:g}x the horizon ({scd.solver.t_end:g} s)" if factor > 1 else ""
    if C.stopped(md):
        kind = "stop"
        summary = (f"the error does not tend to 0: {_STOP_WORDS[md['status']]} at t = {md['t_event']:.6g} s{where} "
                   f"(status {md['status']})")
    else:
        kind = "not-converged"
        summary = (f"max |e| over the last {scd.solver.tail_window:g} s is {C.tail_error(md):.3g} m > {tol:g} m{where}"
                   + ("; it did not halve from the horizon's" if factor > 1 else ""))
    if violated:
        summary += " (implicit premise violated: " + "; ".join(violated) + ")"

    def shows(c: dict) -> bool:
        o = c["oracle"]
        return o["status"] != "ok" or not (o["tail_error_m"] <= tol)

    raise _counterexample(check, summary, scd, kind, confirm_it, shows if kind == "not-converged" else None)


def assert_converges(result: SimulationResult | Scenario, tol: float | None = None, *, extend: bool = True,
                     premises: bool = False, confirm: bool = True) -> dict:
    """Theorem 1 (eq 22) on one run: the error of both magnets tends to 0.

    ``tol`` [m] defaults to :func:`default_tolerance`. ``extend``: a run above ``tol`` at its
    horizon is re-run over longer horizons by the claims' rule (module docstring) before it
    fails. ``premises``: a run that violates an implicit premise of Theorem 1
    (:func:`violated_premises`, at the horizon or in a re-run) is rejected instead of failing,
    which is exactly how ``theorem1-convergence`` tells "holds-under-premises" from
    "falsified". ``confirm``: run the oracle before failing. Returns the deciding metrics.
    """
    res = _as_result(result)
    return _convergence("assert_converges", res, tol, extend, confirm, premises)[0]


# ---------------------------------------------------------------------------------------------
# Contact, Lyapunov function, estimate, current
# ---------------------------------------------------------------------------------------------


def assert_no_contact(result: SimulationResult | Scenario, *, clearance: float = 0.0, confirm: bool = True) -> dict:
    """No magnet touches the track: no gap reaches ``solver.min_gap`` (the run would end in
    ``contact``), and with ``clearance`` > 0 [m] the smallest gap (located between steps) stays
    that far above it. A magnet landing on its skids (``drop``) is not contact; a run whose state
    blew up (``diverged``) fails, since contact cannot be excluded. Returns the metrics."""
    res = _as_result(result)
    sc, m = res.scenario, res.flat
    clearance = float(clearance)
    if not (math.isfinite(clearance) and clearance >= 0.0):
        raise ValueError(f"clearance must be a finite number >= 0 [m], got {clearance!r}")
    _undecided("assert_no_contact", m, sc)
    min_gap = sc.solver.min_gap
    if m["status"] == "contact":
        raise _counterexample("assert_no_contact", f"contact with the track at t = {m['t_event']:.6g} s (a gap "
                              f"reached solver.min_gap = {min_gap:g} m)", sc, "stop", confirm)
    if m["status"] == "diverged":
        raise _counterexample("assert_no_contact", f"the state blew up at t = {m['t_event']:.6g} s (status "
                              "diverged): contact cannot be excluded", sc, "stop", confirm)
    gap = min(m["min_gap_m_1"], m["min_gap_m_2"])
    if clearance > 0.0 and gap < min_gap + clearance:
        raise _counterexample("assert_no_contact", f"smallest gap {gap:.6g} m, less than the clearance "
                              f"{clearance:g} m above contact (solver.min_gap = {min_gap:g} m)", sc, "metric", confirm)
    return m


def assert_lyapunov_nonincreasing(result: SimulationResult | Scenario, *, confirm: bool = True) -> dict:
    """Eqs (23), (25): V does not rise inside a constant-fault segment (segments end where a
    varpi_j changes or a step reference jumps), by the claims' test: a rise counts only above
    max(TOL_V_INCREASE, V_RESOLUTION_FACTOR x the kernel's resolution of V where it rose),
    as ``lyapunov-decrease`` (verify/checks.py: lyapunov_margin) decides. The claim holds under
    the premise :data:`FEASIBLE`; combine with :func:`assume_premises` to test it so."""
    res = _as_result(result)
    sc, m = res.scenario, res.flat
    if sc.law.lyapunov is None:
        raise ValueError(f"law {sc.controller!r} has no Lyapunov function in its registry entry: "
                         "there is no V to check")
    margin = C.lyapunov_margin(m)
    if math.isnan(margin):
        raise ValueError(f"V is not finite on this run (status {m['status']}; a dead actuator, varpi = 0, "
                         "makes zeta = M/varpi infinite): there is no V to check")
    if margin < 0.0:
        thr = C.v_rise_threshold(m)
        summary = (f"V (eq 23) rose by {m['v_max_increase']:.3g} inside a constant-fault segment (largest rise at "
                   f"t = {m['v_rise_time_s']:.6g} s); a rise counts above {thr:.3g} = max({T.TOL_V_INCREASE:g}, "
                   f"{T.V_RESOLUTION_FACTOR:g} x the kernel's resolution of V there, {m['v_rise_resolution']:.3g})")
        if C.infeasible(m):
            summary += f" (implicit premise violated: {FEASIBLE})"
        raise _counterexample("assert_lyapunov_nonincreasing", summary, sc, "v-increase", confirm)
    return m


def _true_zeta(sc: Scenario) -> tuple[float, float]:
    """zeta_j = M_j / varpi_j after the last fault event (eq 21's target; varpi^2 when the fault
    scales the current, eq 14, since the force goes with the current squared)."""
    out = []
    for side, mass in (("left", sc.plant.m1), ("right", sc.plant.m2)):
        f = getattr(sc, f"fault_{side}")
        if f.kind == "intermittent" or f.stuck != 0.0:
            raise ValueError(f"fault_{side}: zeta = M/varpi is constant only for a fault that settles to one "
                             f"degree without a stuck offset (kind none, abrupt or ramp; stuck = 0), got kind "
                             f"{f.kind!r}, stuck {f.stuck:g}")
        if f.kind == "ramp" and f.time + f.duration > sc.solver.t_end:
            raise ValueError(f"fault_{side}: the ramp ends at {f.time + f.duration:g} s, after the horizon "
                             f"solver.t_end = {sc.solver.t_end:g} s: zeta has no final value to compare with")
        w = 1.0 if f.kind == "none" else f.degree
        if sc.model.fault_channel == "current":
            w = w * w
        if w <= 0.0:
            raise ValueError(f"fault_{side}.degree = 0: the actuator is dead and zeta = M/varpi is infinite")
        out.append(mass / w)
    return out[0], out[1]


def assert_estimate_converges(result: SimulationResult | Scenario, rel_tol: float | None = None, *,
                              extend: bool = True, confirm: bool = True) -> dict:
    """Section 4.1 (``adaptation-estimate``): on a run whose error converges (checked first, as
    by :func:`assert_converges`), the estimate zeta_hat_j ends within ``rel_tol`` (default
    TOL_ZETA_REL = 1e-3, relative) of zeta_j = M_j/varpi_j; a run above it is re-run over
    EXTENDED_FACTOR times its horizon and passes if it is within ``rel_tol`` there or its error
    at least halved. For laws tagged ``estimate`` with a ``zeta_hat`` state (the paper's law)."""
    res = _as_result(result)
    sc = res.scenario
    law = sc.law
    if not (law.applies_to({"estimate"}) and "zeta_hat" in law.states):
        raise ValueError(f"law {sc.controller!r} has no estimate zeta_hat (it is not tagged 'estimate' "
                         "with a zeta_hat state)")
    rel_tol = T.TOL_ZETA_REL if rel_tol is None else _check_tol("rel_tol", rel_tol)
    zeta = _true_zeta(sc)
    md, scd = _convergence("assert_estimate_converges", res, None, extend, confirm, premises=False)

    def error(m: dict) -> float:
        return max(abs(m[f"zeta_hat_final_{j}"] - z) / z for j, z in ((1, zeta[0]), (2, zeta[1])))

    err = error(md)
    if err <= rel_tol:
        return md
    if extend:
        long = _longer(scd, T.EXTENDED_FACTOR)
        m2 = simulate(long, record=False).flat
        err2 = error(m2)
        if m2["status"] == "ok" and (err2 <= rel_tol or err2 <= T.SLOW_DECAY * err):
            return m2
        md, scd, err = m2, long, err2
    _undecided("assert_estimate_converges", md, scd)
    z = ", ".join(f"zeta_hat_{j} = {md[f'zeta_hat_final_{j}']:.9g} kg (zeta_{j} = {zeta[j - 1]:.9g} kg)" for j in (1, 2))
    raise _counterexample("assert_estimate_converges", f"at t = {scd.solver.t_end:g} s {z}: largest relative "
                          f"error {err:.3g} > {rel_tol:g}", scd, "metric", confirm)


def assert_current_bounded(result: SimulationResult | Scenario, i_max: float, *, confirm: bool = True) -> dict:
    """The actual coil current of both magnets stays at or below ``i_max`` [A] over the run (its
    largest value is located between steps, not sampled). Returns the metrics."""
    res = _as_result(result)
    sc, m = res.scenario, res.flat
    i_max = _check_tol("i_max", i_max)
    _undecided("assert_current_bounded", m, sc)
    i = max(m["max_current_a_1"], m["max_current_a_2"])
    if not i <= i_max:
        side = "left" if m["max_current_a_1"] >= m["max_current_a_2"] else "right"
        raise _counterexample("assert_current_bounded", f"the {side} coil current reaches {i:.6g} A > {i_max:g} A",
                              sc, "metric", confirm)
    return m


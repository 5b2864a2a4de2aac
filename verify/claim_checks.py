"""The sixteen checks behind the claims' verdicts, one function per claim (the registry that
names them is :mod:`verify.claims`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from maglev.experiments import experiment
from maglev.paper import REPORTED as PAPER_NUMBERS
from maglev.params import Scenario
from maglev.presets import REALISTIC, apply_preset
from maglev.simulate import simulate

from . import checks as C
from . import proof
from . import tolerances as T
from .commands import command
from .context import Context, scenario_key
from .counterexamples import (_counterexample, _distance_to_paper, _reduced_candidates, _sorted_candidates,
                              longer_look_sentence, unconstrained)
from maglev.asymptotic import CLASSES as ASYMPTOTIC_CLASSES
from .decision import (FEASIBLE, IN_GAP, TENDS_TO_ZERO, Outcome, _final_convergence, _longer, _needs_long_look,
                       limit_of_run, premise_verdict)
from .evaluate import evaluate, evaluate_or_raise
from .falsify import falsify, hypothesis_search
from .robustness import formula_margin
from .space import FULL, GLOBAL, PAPER, THEOREM, Space
from maglev.asymptotic import classify_scenario, windup


# ---------------------------------------------------------------------------------------------
# Convergence-type claims over a space (Theorem 1 and its variants)
# ---------------------------------------------------------------------------------------------


def _convergence_over(ctx: Context, claim_id: str, space: Space, select=None, search: bool = True,
                      extra_scenarios: list[Scenario] | None = None, label: str = "") -> Outcome:
    """An asymptotic claim (lim e = 0, eq 22) over a space: each sampled run's limit
    (:func:`verify.decision.limit_of_run`); only a ``persistent`` or ``diverging`` run meeting
    both implicit premises, confirmed by the oracle, falsifies it; stops and infeasible runs
    that do not tend to 0 violate a named premise; ``converging`` runs hold, however slow."""
    mc = ctx.monte_carlo(space)
    U, scs, ms = mc["U"], mc["scenarios"], mc["metrics"]
    idx = [i for i in range(len(scs)) if select is None or select(scs[i])]
    n_conv = 0
    by_how = {"at the horizon": 0, "extended": 0, "long": 0, "converging": 0}
    converging: list[tuple[float, float, int]] = []  # (time to tolerance, rate, sample) of converging runs
    latest_converged: tuple[float, int] | None = None  # (horizon, sample) of the latest converged run
    fail_premises, fail_infeasible, fail_stop = [], [], []
    refuting: dict[int, dict] = {}  # sample -> its limit, for the persistent/diverging failures
    worst = None
    de_cex = None
    n_undecided = 0
    tally = ctx.tally(claim_id, mc, population=label.rstrip(", ") if select is not None else "every sample of the space")

    for i in idx:
        lim = ctx.limit(mc, i)
        feas = not (C.infeasible(ms[i]) or C.infeasible((mc["extended"].get(i) or ms[i])))
        stop = lim["kind"] == "stopped"
        violated = ([] if feas else [ctx.feasible_premise]) + ([IN_GAP] if stop else [])
        if lim["kind"] in TENDS_TO_ZERO:
            n_conv += 1
            if lim["kind"] == "converging":
                by_how["converging"] += 1
                converging.append((lim.get("time_to_tolerance_s", math.nan), lim.get("rate_per_s", math.nan), i))
            else:
                factor = lim["horizon_s"] / scs[i].solver.t_end
                by_how["at the horizon" if factor == 1 else ("long" if factor > T.EXTENDED_FACTOR else "extended")] += 1
                if factor > 1 and (latest_converged is None or lim["horizon_s"] > latest_converged[0]):
                    latest_converged = (lim["horizon_s"], i)
            tally.add(i, False, violated)
            continue
        if lim["kind"] == "undecided":
            n_undecided += 1  # neither a success nor a failure (step budget hit, refused, or no class yet)
            tally.skip(i)
            continue
        tally.add(i, True, violated)
        m_dec = mc["extended"].get(i) or ms[i]
        marg = C.convergence_margin(m_dec, lim["horizon_s"])
        if worst is None or marg < worst[0]:
            worst = (marg, i)
        if feas and not stop:
            fail_premises.append(i)
            refuting[i] = lim
        elif not feas:
            fail_infeasible.append(i)
        else:
            fail_stop.append(i)
    n = len(idx)
    n_corpus = sum(1 for i in idx if i >= mc["n"])  # the corpus points follow the random sample
    kinds = {k: sum(1 for i in idx if ctx.limit(mc, i)["kind"] == k) for k in ASYMPTOTIC_CLASSES}
    slowest = max((c for c in converging if c[0] == c[0]), default=None)
    details: dict[str, Any] = {
        "space": space.name, "space_description": space.description, "samples": n,
        "tend_to_zero": n_conv, "converged_at_horizon": by_how["at the horizon"],
        "converged_within_extended_horizon": by_how["extended"], "converged_within_long_horizon": by_how["long"],
        "converging_at_longest_look": by_how["converging"],
        "asymptotic_classes": kinds,
        "slowest_converging": None if slowest is None else {
            "time_to_tolerance_s": slowest[0], "rate_per_s": slowest[1], "params": space.point(U[slowest[2]]),
            "command": command(scs[slowest[2]]), "limit": ctx.limit(mc, slowest[2])},
        "latest_converged": None if latest_converged is None else {
            "converged_by_s": latest_converged[0], "params": space.point(U[latest_converged[1]])},
        "failed_meeting_implicit_premises": len(fail_premises),
        "failed_with_negative_sqrt_argument": len(fail_infeasible),
        "failed_by_stop_while_feasible": len(fail_stop),
        "fraction_satisfying": n_conv / max(1, n),
        "undecided_step_limit_or_refused": n_undecided,
        "corpus_points": n_corpus,
        "slow_not_rerun": mc["slow_capped"],
    }
    if slowest is not None and "estimate" in ctx.law.tags:
        details["slowest_converging"].update(_windup_evidence(ctx, _longer(scs[slowest[2]], ctx.limit(mc, slowest[2])["horizon_s"]
                                                                          / scs[slowest[2]].solver.t_end)))
    if worst is not None:
        i = worst[1]
        details["worst_case"] = {"margin": worst[0], "outcome": C.outcome(ms[i]), "limit": ctx.limit(mc, i)["kind"],
                                 "tail_error_m": C.tail_error(ms[i]), "params": space.point(U[i])}
    # Falsification by search: the same margin, minimised.
    if search:
        rep = falsify(space, _premised_convergence_margin, ctx.profile.de_runs, ctx.profile.de_budget, ctx.profile.root_seed)
        ctx.simulations += rep.summary()["simulations_total"]
        details["falsification"] = rep.summary()
        details["falsification"]["margin"] = ("premised: < 0 only for a feasible, in-gap trajectory classified "
                                               "persistent or diverging (maglev/asymptotic.py)")
        # The formula as stated, without the implicit premises, at the horizon (ARCH-COMP's usual setting):
        # a bounded proxy of the claim (|e| at one horizon), reported beside it.
        raw = falsify(space, formula_margin(claim_id), ctx.profile.de_runs,
                      ctx.profile.de_budget, ctx.profile.root_seed + 7)
        ctx.simulations += raw.summary()["simulations_total"]
        details["falsification_as_stated"] = raw.summary()
        if raw.best() is not None and raw.best().best_margin < 0:
            details["falsification_as_stated"]["best_params"] = space.point(raw.best().best_u)
        best = rep.best()
        if best is not None and best.best_margin < 0:
            details["falsification"]["best_params"] = space.point(best.best_u)
            fail_premises.append(None)
            de_cex = space.scenario(best.best_u)
    extra_fails: list[Scenario] = []
    if extra_scenarios:
        for sc in extra_scenarios:
            m = simulate(sc, record=False).flat
            lim = limit_of_run(sc, m, None, ctx.classify)
            details.setdefault("paper_scenarios", []).append(
                {"command": command(sc), "outcome": C.outcome(m), "limit": lim["kind"], "tail_error_m": C.tail_error(m),
                 "infeasible": C.infeasible(m)})
            if lim["kind"] not in TENDS_TO_ZERO and lim["kind"] != "undecided":
                (fail_premises if not (C.infeasible(m) or C.stopped(m)) else fail_infeasible).append(None)
                extra_fails.append(sc)
    # The stops are physics eq (12) does not have: re-run the stopped failures without them (skids 1 m
    # away, contact at 1 nm) to see whether the mathematical model itself converges there.
    stopped_fails = [i for i in fail_infeasible + fail_stop if i is not None and C.stopped(ms[i])][:40]
    if stopped_fails:
        free = [unconstrained(scs[i]) for i in stopped_fails]
        mf = evaluate(free)
        ctx.simulations += len(free)
        details["stopped_failures_without_stops"] = {
            "rerun": len(free), "converged": sum(C.converged(m) for m in mf),
            "still_stopped": sum(C.stopped(m) for m in mf),
            "how": "plant.rest_gap = 1 m (skids out of reach), solver.min_gap = 1e-9 m, same start"}
    verdict = premise_verdict(len(fail_premises), len(fail_infeasible) + len(fail_stop))
    violated = ([ctx.feasible_premise] if fail_infeasible else []) + ([IN_GAP] if fail_stop else [])
    premise = "; ".join(violated) if verdict == "holds-under-premises" else None
    cex = None
    cand = [i for i in fail_premises if i is not None] or fail_infeasible + fail_stop
    cand = [i for i in cand if i is not None]
    if extra_fails:  # one of the paper's own scenarios fails: that is the counterexample to show
        m0 = simulate(extra_fails[0], record=False).flat
        cex = _counterexample(ctx, claim_id, None, extra_fails, "stop" if C.stopped(m0) else "not-converged",
                              note="one of the paper's own scenarios")
    elif cand:
        # Stopped runs first (short to re-run with the oracle), then the closest to the paper's values.
        order = sorted(cand, key=lambda i: (not C.stopped(ms[i]), _distance_to_paper(space, U[i])))
        kind = "stop" if C.stopped(ms[order[0]]) else "not-converged"
        if kind == "stop":
            stops = [i for i in order if C.stopped(ms[i])]
            scen, deps = _reduced_candidates(ctx, space, U, stops, lambda m, sc: C.stopped(m) and (select is None or select(sc)))
        else:
            scen = [_longer(scs[i], ctx.limit(mc, i)["horizon_s"] / scs[i].solver.t_end) for i in order]
            deps = None
        cex = _counterexample(ctx, claim_id, space, scen, kind,
                              note=f"{label} reduced towards the paper's scenario", deps=deps)
        if cex is not None and kind == "not-converged" and cex.get("command"):
            cex["limit"] = refuting.get(order[0])
    elif de_cex is not None:
        cex = _counterexample(ctx, claim_id, space, [_longer(de_cex, T.EXTENDED_FACTOR)],
                              "not-converged", note=f"{label} found by differential evolution")
    unconfirmed = ""
    if verdict == "falsified" and not (cex and cex.get("command")):
        # No failure meeting the premises survived the oracle: kernel-only failures are not evidence.
        verdict = premise_verdict(0, len(fail_infeasible) + len(fail_stop))
        premise = "; ".join(violated) if verdict == "holds-under-premises" else None
        unconfirmed = (f" {len(fail_premises)} kernel failure(s) meeting the premises were not confirmed by the "
                       f"oracle and are not counted.")
    corpus_note = (f", {n_corpus} of them {'a hard case' if n_corpus == 1 else 'hard cases'} from verify/corpus.py"
                   if n_corpus else "")
    n_persist = sum(1 for i in fail_premises if i is not None and refuting[i]["kind"] == "persistent")
    n_diverge = sum(1 for i in fail_premises if i is not None and refuting[i]["kind"] == "diverging")
    ev = (f"{n_conv}/{n} sampled trajectories ({space.name} space{corpus_note}) tend to 0: "
          f"{by_how['at the horizon']} reach |e| <= {T.TOL_ERROR_M:g} m over the last {T.TAIL_WINDOW_S:g} s of the "
          f"horizon, {by_how['extended']} within {T.EXTENDED_FACTOR:g}x it, {by_how['long']} within "
          f"{T.LONG_FACTOR:g}x it, {by_how['converging']} are still converging at their last look "
          f"(maglev/asymptotic.py: a decaying envelope, or V falling with a bounded integral of k s^2)"
          + slowest_sentence(details) + "; "
          f"not tending to 0: {len(fail_infeasible)} with {ctx.infeasible_label}, {len(fail_stop)} stopped "
          f"(contact/drop/no lift-off) while feasible, {len(fail_premises)} meeting both implicit premises"
          + (f" ({n_persist} persistent, {n_diverge} diverging)" if n_persist or n_diverge else "")
          + f".{unconfirmed}"
          + (f" {n_undecided} undecided (the integrator's step budget, a refused scenario, or no class over the "
             f"last look)." if n_undecided else ""))
    if search:
        f = details["falsification"]
        fr = details["falsification_as_stated"]
        ev += (f" Falsifier (differential evolution, {f['runs']} seeds x {f['budget_per_run']} sims) on the formula as "
               f"stated, a bounded proxy (|e| at the horizon, stops count): rate {fr['falsification_rate']:.2f}, sims "
               f"to falsify {fr['simulations_to_falsify']}; on the claim with its implicit premises (feasible, in gap, "
               f"persistent or diverging): rate {f['falsification_rate']:.2f}, sims to falsify "
               f"{f['simulations_to_falsify']}." + refused_note(f, fr))
    ev += longer_look_sentence(cex)
    return Outcome(verdict, ev, details, cex, premise)


def _windup_evidence(ctx: Context, sc: Scenario) -> dict[str, Any]:
    """Where a slow run's slowness comes from (eqs 20-21 with a unilateral actuator): each
    magnet's zeta_hat against the true zeta = M/varpi and the time its command sat on the zero
    clip; and the same run with the law's projection option (not the paper's law: a diagnosis)."""
    ctx.simulations += 2
    proj = sc.with_updates({"gains.adaptation": "projection"})
    c, m = classify_scenario(proj, T.TOL_ERROR_M)
    return {"windup": windup(sc), "with_projection": {"kind": c.kind, "tail_error_m": C.tail_error(m),
                                                      "status": m["status"], "reason": c.reason}}


def slowest_sentence(details: dict) -> str:
    """The evidence's clause on the slowest convergence found ("" when every run converged at
    its horizon)."""
    s, late = details.get("slowest_converging"), details.get("latest_converged")
    parts = []
    if s is not None:
        parts.append(f"slowest still converging: at its last look ({s['limit']['horizon_s']:g} s) the error envelope "
                     f"decays at {s['rate_per_s']:.2g} 1/s, which extrapolates to {T.TOL_ERROR_M:g} m at "
                     f"t = {s['time_to_tolerance_s']:.3g} s (an extrapolation; a longer look, --long-factor, measures it)")
    if s is not None and s.get("windup"):
        # the magnet whose estimate is farthest from its zeta = M/varpi at the end
        j, w = max(s["windup"].items(), key=lambda kv: abs(math.log(max(kv[1]["zeta_hat_end_kg"], 1e-9)
                                                                      / kv[1]["zeta_kg"])) if kv[1]["zeta_kg"] else 0.0)
        p = s["with_projection"]
        # wind-up: time on the clip and an estimate that overshot zeta; else the estimate is just slow
        wound = w["time_on_zero_clip_s"] > 0 and w["zeta_hat_max_kg"] > w["zeta_kg"]
        why = ("wind-up: the estimate overshot zeta, with the command on its zero clip" if wound
               else "no wind-up: the estimate is still climbing towards zeta" if w["zeta_hat_end_kg"] < w["zeta_kg"]
               else "no wind-up: the estimate is still coming down to zeta")
        parts[-1] += (f"; there zeta_hat_{j} goes {w['zeta_hat_start_kg']:.3g} -> {w['zeta_hat_end_kg']:.3g} kg (peak "
                      f"{w['zeta_hat_max_kg']:.3g}) against zeta = M/varpi = {w['zeta_kg']:.3g} kg, with "
                      f"{w['time_on_zero_clip_s']:.3g} s on the zero clip ({why}); with the projection option (not "
                      f"the paper's law) the same run is {p['kind']} (tail error {p['tail_error_m']:.2g} m)")
    if late is not None:
        parts.append(f"latest to converge: by {late['converged_by_s']:g} s")
    return f" ({'; '.join(parts)})" if parts else ""


def refused_note(*summaries: dict) -> str:
    """The falsifier's samples the core refused (status error), as a sentence of the evidence; ""
    when there were none. A refused sample is counted apart, never read as satisfying the claim."""
    refused = sum(f["refused_samples"] for f in summaries)
    total = sum(f["simulations_total"] for f in summaries)
    if not refused:
        return ""
    return (f" {refused}/{total} falsifier samples ({refused / total:.1%}) were refused by the core "
            f"(status error): counted apart, neither a pass nor a counterexample.")


# ---------------------------------------------------------------------------------------------
# The checks
# ---------------------------------------------------------------------------------------------


def check_theorem1(ctx: Context) -> Outcome:
    papers = [experiment(1, 2), experiment(2, 2),
              experiment(1, 2).with_updates({"fault_right.kind": "abrupt", "fault_right.degree": 0.5, "fault_right.time": 5.0})]
    out = _convergence_over(ctx, "theorem1-convergence", THEOREM, extra_scenarios=papers,
                            label="theorem space,")
    # decided by the premised margin (with its extended-horizon re-runs), guided by the premised
    # formula's robustness (the margin is flat wherever a premise fails or the run converges)
    hyp = hypothesis_search(THEOREM, _premised_convergence_margin, ctx.profile.hypothesis_examples,
                            ctx.profile.derandomize, ctx.profile.root_seed,
                            guide=formula_margin("theorem1-convergence", premised=True))
    ctx.simulations += hyp["examples"]
    out.details["hypothesis_premised_property"] = _hyp_public(THEOREM, hyp)
    if hyp["falsified"]:
        # A feasible, in-gap, non-converging trajectory: a counterexample meeting every premise.
        sc = THEOREM.scenario(hyp["minimal_failing_u"])
        cex = _counterexample(ctx, "theorem1-convergence", THEOREM, [sc], "not-converged",
                              "hypothesis, shrunk towards the paper's scenario")
        if cex and cex.get("command"):
            out.verdict, out.counterexample, out.premise = "falsified", cex, None
    out.evidence += (f" Hypothesis ({hyp['examples']} examples, shrinking towards the paper's values) on "
                     f"'converges or violates an implicit premise': "
                     f"{'FAILED' if hyp['falsified'] else 'no failure'}.")
    return out


class _PremisedConvergence:
    """The margin of Theorem 1's premised property, >= 0 unless the trajectory meets both
    implicit premises and does not tend to 0: slow runs are re-run over the extended (and long)
    horizon and, still above the tolerance there, classified (maglev/asymptotic.py); only a
    persistent or diverging class is < 0.

    A search asks for the margins of a whole generation at once; :meth:`prepare` runs that
    generation's longer runs as two batches on every core (the extended ones, then the long
    ones those call for) instead of one after the other in the margin. Each is the same
    simulation of the same scenario, so the margin is the same number either way; a margin
    asked for alone (hypothesis's examples) simulates its own."""

    def __init__(self):
        self._runs: dict[str, dict] = {}

    @staticmethod
    def _open(m: dict) -> bool:
        return not (C.infeasible(m) or C.stopped(m) or C.converged(m))

    def _keep(self, scs: list[Scenario]) -> list[dict]:
        ms = evaluate(scs)
        for sc, m in zip(scs, ms):
            if m.get("status") != "error":  # a refused one raises in __call__, as it always did
                self._runs[scenario_key(sc)] = m
        return ms

    def prepare(self, ms: list[dict], scs: list[Scenario]) -> None:
        """Simulate, as batches, the longer runs :meth:`__call__` will need for (ms, scs)."""
        self._runs = {}
        todo = [(m, sc) for m, sc in zip(ms, scs) if m.get("status") != "error" and self._open(m)]
        ext = self._keep([_longer(sc, T.EXTENDED_FACTOR) for _, sc in todo])
        self._keep([_longer(sc, T.LONG_FACTOR) for (m, sc), m2 in zip(todo, ext)
                    if m2.get("status") != "error" and not (C.infeasible(m2) or C.stopped(m2))
                    and _needs_long_look(m, m2)])

    def _run(self, sc: Scenario) -> dict:
        m = self._runs.pop(scenario_key(sc), None) if self._runs else None
        return m if m is not None else simulate(sc, record=False).flat

    def __call__(self, m: dict, sc: Scenario) -> float:
        if not self._open(m):
            return 1.0
        long = _longer(sc, T.EXTENDED_FACTOR)
        m2 = self._run(long)
        if not (C.infeasible(m2) or C.stopped(m2)) and _needs_long_look(m, m2):
            long = _longer(sc, T.LONG_FACTOR)
            m2 = {**self._run(long), "_long": True}
        if C.infeasible(m2) or C.stopped(m2):
            return 1.0
        if _final_convergence(m, m2)[0]:
            return 0.5
        cls = classify_scenario(long, T.TOL_ERROR_M)[0]
        if cls.kind in TENDS_TO_ZERO:
            return 0.25
        if not cls.refutes:  # undecided: neither a pass nor a counterexample
            return 0.0
        return C.convergence_margin(m2, long.solver.t_end)


#: See :class:`_PremisedConvergence`.
_premised_convergence_margin = _PremisedConvergence()


def _hyp_public(space: Space, hyp: dict) -> dict:
    d = {k: v for k, v in hyp.items() if k != "minimal_failing_u"}
    if hyp["minimal_failing_u"] is not None:
        d["minimal_failing_params"] = space.point(hyp["minimal_failing_u"])
    return d


def check_both_actuators(ctx: Context) -> Outcome:
    both = ctx.experiment(1, 2).with_updates({"fault_right.kind": "abrupt", "fault_right.degree": 0.5, "fault_right.time": 5.0})
    return _convergence_over(ctx, "both-actuators", ctx.theorem_space(),
                             select=lambda sc: sc.fault_right.kind != "none" and sc.fault_left.kind != "none",
                             search=False, extra_scenarios=[both], label="both sides faulty,")


def check_paper_gains(ctx: Context) -> Outcome:
    return _convergence_over(ctx, "paper-gains-convergence", ctx.space(PAPER), search=True,
                             label=f"{ctx.defaults_label},")


def check_lyapunov(ctx: Context) -> Outcome:
    mc = ctx.monte_carlo(THEOREM)
    U, scs, ms = mc["U"], mc["scenarios"], mc["metrics"]
    rise = [i for i, m in enumerate(ms) if C.lyapunov_margin(m) < 0]
    rise_feasible = [i for i in rise if not C.infeasible(ms[i])]
    n = len(ms)
    tally = ctx.tally("lyapunov-decrease", mc)
    for i, m in enumerate(ms):
        if C.undecided(m):
            tally.skip(i)
        else:
            tally.add(i, C.lyapunov_margin(m) < 0, [FEASIBLE] if C.infeasible(m) else [])
    worst = max(range(n), key=lambda i: ms[i]["v_max_increase"])
    details = {"space": THEOREM.name, "samples": n, "v_rise_above_tolerance": len(rise),
               "v_rise_while_feasible": len(rise_feasible),
               "largest_rise": ms[worst]["v_max_increase"], "largest_rise_params": THEOREM.point(U[worst]),
               "largest_rise_feasible_run": max((ms[i]["v_max_increase"] for i in range(n) if not C.infeasible(ms[i])), default=None)}
    rep = falsify(THEOREM, formula_margin("lyapunov-decrease", premised=True),
                  ctx.profile.de_runs, ctx.profile.de_budget, ctx.profile.root_seed + 1)
    ctx.simulations += rep.summary()["simulations_total"]
    details["falsification_feasible_only"] = rep.summary()
    # the formula sees the law's feasibility at its samples; a point counts only if the observer's
    # located minimum of the margin says feasible too
    de_feasible = rep.rate > 0 and not C.infeasible(_metrics(THEOREM.scenario(rep.best().best_u)))
    n_fp = len(rise_feasible) + (1 if de_feasible else 0)
    verdict = premise_verdict(n_fp, len(rise))
    cex = None
    unconfirmed_rise = 0
    if rise_feasible or de_feasible:
        cands = _sorted_candidates(THEOREM, U, scs, rise_feasible) if rise_feasible else [THEOREM.scenario(rep.best().best_u)]
        cex = _counterexample(ctx, "lyapunov-decrease", THEOREM, cands, "v-increase", "V rises while the law is feasible")
        if not (cex and cex.get("command")):
            verdict = premise_verdict(0, len(rise))  # the kernel's rise is not confirmed: not counted
            unconfirmed_rise = len(rise_feasible)
    infeasible_rise = [i for i in rise if i not in set(rise_feasible)]
    if not (cex and cex.get("command")) and infeasible_rise:  # then show where V does rise: an infeasible law
        cands, deps = _reduced_candidates(ctx, THEOREM, U, infeasible_rise, lambda m, sc: C.lyapunov_margin(m) < 0)
        cex = _counterexample(ctx, "lyapunov-decrease", THEOREM, cands, "v-increase",
                              "V rises where the sqrt argument of eq (20) is negative; reduced towards Section 5", deps)
    # The verdict rests on the identity; the sampled runs check the implementation against it.
    sym = proof.summary()
    details["symbolic"] = sym
    if not sym["identity_holds_where_feasible"]:
        verdict, cex = "falsified", None
    ev = ("Symbolically (sympy, verify/proof.py): along eq (12) under (20)-(21), dV/dt + k(s1^2 + s2^2) is "
          + ("identically 0 where the square-root argument is >= 0" if sym["identity_holds_where_feasible"] else
             f"NOT 0 where the square-root argument is >= 0: {sym['dV/dt + k sum s_j^2 where the square-root argument >= 0']}")
          + "; where it is negative (i_j = 0) it is sum_j (varpi_j/M_j) zeta_hat_j s_j gamma_j, positive wherever "
          "s_j < 0 there (zeta_hat_j gamma_j < 0): V can rise only with the law infeasible. The sampled runs check "
          "the implementation: "
          f"V (eq 23) rose by more than {T.TOL_V_INCREASE:g} inside a constant-fault segment in {len(rise)}/{n} "
          f"sampled trajectories, {len(rise_feasible)} of them with a real-valued law throughout; "
          f"largest rise on a feasible run {details['largest_rise_feasible_run']:.3g}."
          + (f" The oracle does not confirm the rise on a feasible run (kernel-only, so not counted in the verdict; "
             f"the bounds below count the kernel's runs)." if unconfirmed_rise else "")
          + f" Feasible-only falsifier rate {rep.rate:.2f}." + refused_note(rep.summary()))
    return Outcome(verdict, ev, details, cex, FEASIBLE if verdict == "holds-under-premises" else None)


def check_sqrt(ctx: Context) -> Outcome:
    out_d: dict[str, Any] = {}
    cands_all, deps_all = [], []
    infeasible_fails = lambda m, sc: C.sqrt_margin(m) < 0  # noqa: E731
    for space in (PAPER, THEOREM):
        mc = ctx.monte_carlo(space)
        U, scs, ms = mc["U"], mc["scenarios"], mc["metrics"]
        bad = [i for i, m in enumerate(ms) if C.infeasible(m)]
        bad_conv = [i for i in bad if _final_convergence(ms[i], mc["extended"].get(i))[0]]
        tally = ctx.tally("sqrt-feasibility", mc)
        for i, m in enumerate(ms):
            if C.undecided(m):
                tally.skip(i)
            else:
                tally.add(i, C.infeasible(m))
        out_d[space.name] = {"samples": len(ms), "negative_sqrt_argument": len(bad),
                             "of_which_still_converged": len(bad_conv),
                             "fraction_feasible": 1 - len(bad) / max(1, len(ms))}
        if not cands_all and bad:
            cands_all, deps_all = _reduced_candidates(ctx, space, U, bad, infeasible_fails)
    rep = falsify(PAPER, formula_margin("sqrt-feasibility"), ctx.profile.de_runs, ctx.profile.de_budget,
                  ctx.profile.root_seed + 2)
    ctx.simulations += rep.summary()["simulations_total"]
    out_d["falsification_paper_gains"] = rep.summary()
    if rep.rate > 0:
        out_d["falsification_paper_gains"]["best_params"] = PAPER.point(rep.best().best_u)
    papers = {f"exp{a}-case{b}": simulate(experiment(a, b), record=False).flat
              for a in (1, 2) for b in (1, 2)}
    out_d["paper_experiments_min_sqrt_arg_a2"] = {k: C.sqrt_margin(m) for k, m in papers.items()}
    cex = _counterexample(ctx, "sqrt-feasibility", PAPER, cands_all, "infeasible",
                          "paper's gains; reduced to the departures from Section 5 the failure needs",
                          deps_all) if cands_all else None
    confirmed = bool(cex and cex.get("command"))
    verdict = "falsified" if confirmed else "holds"
    p, t = out_d["paper-gains"], out_d["theorem"]
    ev = (f"The argument of the square root in eq (20) went negative in {p['negative_sqrt_argument']}/{p['samples']} "
          f"trajectories with the paper's gains ({p['of_which_still_converged']} of them still converged) and "
          f"{t['negative_sqrt_argument']}/{t['samples']} over the theorem's gain range; on the paper's four "
          f"experiments its minimum is {min(out_d['paper_experiments_min_sqrt_arg_a2'].values()):.3g} A^2 (> 0). "
          f"Falsifier at the paper's gains: rate {rep.rate:.2f}, sims to falsify {rep.summary()['simulations_to_falsify']}."
          + refused_note(rep.summary()))
    return Outcome(verdict, ev, out_d, cex)


def check_global(ctx: Context) -> Outcome:
    space = ctx.space(GLOBAL)
    mc = ctx.monte_carlo(space)
    U, scs, ms, ext = mc["U"], mc["scenarios"], mc["metrics"], mc["extended"]
    # asymptotic stability: a run fails only if it does not tend to 0 (maglev/asymptotic.py)
    fails = [i for i in range(len(ms)) if ctx.limit(mc, i)["kind"] not in TENDS_TO_ZERO + ("undecided",)]
    tally = ctx.tally("global-stability", mc)
    failed = set(fails)
    for i in range(len(ms)):
        if ctx.limit(mc, i)["kind"] == "undecided":
            tally.skip(i)
        else:
            tally.add(i, i in failed)
    paper_start = space.scenario(space.nominal_u())
    pm = simulate(paper_start, record=False).flat
    details = {"space": space.name, "space_description": space.description, "samples": len(ms),
               "converged": len(ms) - len(fails),
               "outcomes": {k: sum(C.outcome(m) == k for m in ms) for k in ("converged", "slow", "contact", "drop", "diverged")},
               "failed_with_negative_sqrt_argument": sum(C.infeasible(ms[i]) for i in fails),
               "asymptotic_classes": {k: sum(ctx.limit(mc, i)["kind"] == k for i in range(len(ms)))
                                      for k in ASYMPTOTIC_CLASSES},
               "paper_start": {"command": command(paper_start), "outcome": C.outcome(pm), "t_event_s": pm["t_event"],
                               "infeasible_time_s": pm["infeasible_time_s_1"] + pm["infeasible_time_s_2"]}}
    cands = ([paper_start] if not C.converged(pm) else []) + _sorted_candidates(space, U, scs, fails)
    cex = None
    if cands:
        first_m = pm if not C.converged(pm) else ms[fails[0]]
        cex = _counterexample(ctx, "global-stability", space, cands,
                              "stop" if C.stopped(first_m) else "not-converged",
                              "the paper's own start: 20 mm at rest, constant 12-mm target")
    verdict = "falsified" if (cex and cex.get("command")) else "holds"
    # the longest time either magnet spent with the law infeasible (the two are summed in details)
    infeasible_ms = max(pm["infeasible_time_s_1"], pm["infeasible_time_s_2"]) * 1e3
    ends = (f"ends in {pm['status']} at t = {pm['t_event']:.3g} s" if pm["status"] != "ok"
            else f"ends {C.outcome(pm)} at the {pm['t_event']:.3g}-s horizon")
    n_contact = details["outcomes"]["contact"]
    ev = (f"From {len(ms)} initial states (gaps 1-20 mm, velocities +-0.2 m/s, constant target 8-16 mm, "
          f"{ctx.defaults_label}) {len(ms) - len(fails)} tend to 0 (converged or converging), {n_contact} hit the track "
          f"and {len(fails) - n_contact} otherwise do not tend to 0. "
          f"The paper's own start (20 mm at rest, constant 12-mm target) {ends}"
          + (f", after {infeasible_ms:.3g} ms with {ctx.infeasible_label}" if infeasible_ms > 0 else "")
          + (": the stability is not global." if fails or not C.converged(pm) else "."))
    return Outcome(verdict, ev, details, cex)


def _metrics(sc: Scenario) -> dict:
    return simulate(sc, record=False).flat


def check_exp1_liftoff(ctx: Context) -> Outcome:
    sc = experiment(1, 1)
    res = simulate(sc, record=True)
    m = res.flat
    chat = C.chattering_index(res.signals["t"], res.signals["i_act1"])
    step = experiment(1, 1).with_updates({"reference.kind": "step"})
    ms = _metrics(step)
    reach = m["reach_time_s_1"]
    ok = (reach <= PAPER_NUMBERS["exp1_liftoff_reach_s"] and m["overshoot_pct_1"] <= T.OVERSHOOT_PCT
          and chat <= T.CHATTER_INDEX_MAX and C.converged(m))
    details = {"reach_time_s": reach, "overshoot_pct": m["overshoot_pct_1"], "chattering_index": chat,
               "tail_error_m": C.tail_error(m), "liftoff_duration_assumed_s": sc.reference.liftoff_duration,
               "step_command": {"command": command(step), "outcome": C.outcome(ms), "t_event_s": ms["t_event"]}}
    cex = None
    if not C.converged(ms):
        cex = _counterexample(ctx, "exp1-liftoff", None, [step], "stop" if C.stopped(ms) else "not-converged",
                              "a step suspension command instead of the assumed lift-off trajectory")
    verdict = ("holds-under-premises" if C.stopped(ms) or not C.converged(ms) else "holds") if ok else "not-reproduced"
    ev = (f"Design model, assumed {sc.reference.liftoff_duration:g}-s quintic lift-off: within 2 % of the target "
          f"{reach:.3g} s after the command (paper: within 0.5 s), overshoot {m['overshoot_pct_1']:.2g} %, "
          f"chattering index {chat:.3f} (<= {T.CHATTER_INDEX_MAX}). The reach time is set by the assumed lift-off "
          f"duration, not by the law. With a step command instead the magnet ends in {ms['status']} at "
          f"t = {ms['t_event']:.3g} s.")
    return Outcome(verdict, ev, details, cex,
                   "the suspension command is a smooth lift-off trajectory (assumed quintic, reference.liftoff_duration), "
                   "not a step" if verdict == "holds-under-premises" else None)


def _number_rows(pairs: list[tuple[str, float | None, float]]) -> tuple[bool, list[dict]]:
    rows = [{"quantity": q, "simulated": v, "paper": p, "matches": C.reported_matches(v, p)} for q, v, p in pairs]
    return all(r["matches"] for r in rows), rows


def _experiment_numbers(ctx: Context, number: int, base: Scenario | None = None) -> dict:
    """Experiment ``number`` case 2 with the adaptive law, the passive law at the paper's K_f and
    at the passive design (``passive_lmi``: lmi/'s, or ``verify --gains``'s), and case 1 adaptive."""
    a = _metrics(experiment(number, 2, "adaptive", base))
    pa = _metrics(experiment(number, 2, "passive", base))
    c1 = _metrics(experiment(number, 1, "adaptive", base))
    lmi = _metrics(ctx.passive_design(number, 2, base))
    return {"adaptive": a, "passive": pa, "case1": c1, "passive_lmi": lmi}


def _design(ctx: Context, default: str) -> str:
    """The evidence's name of the passive design: ``default`` (the words the committed report
    uses for lmi/'s design) unless ``verify --gains`` gave another."""
    return default if ctx.passive_gains is None else ctx.passive_design_label


def _with_design(ctx: Context, details: dict) -> dict:
    """``details`` with the gains document named when ``verify --gains`` gave one."""
    return details if ctx.passive_gains is None else {**details, "passive_design_gains": ctx.gains_label}


def check_exp1_fault(ctx: Context) -> Outcome:
    r = _experiment_numbers(ctx, 1)
    a, pa = r["adaptive"], r["passive"]
    full = _experiment_numbers(ctx, 1, Scenario().with_updates({"model.plant": "full"}))
    match, rows = _number_rows([
        ("proposed: peak error after the fault [%]", a["peak_error_pct_after_fault_1"], PAPER_NUMBERS["exp1_adaptive_error_pct_at_fault"]),
        ("passive: peak error after the fault [%]", pa["peak_error_pct_after_fault_1"] if pa["status"] == "ok" else None,
         PAPER_NUMBERS["exp1_passive_error_pct_at_fault"])])
    details = {"rows": rows, "adaptive_outcome": C.outcome(a), "passive_outcome": C.outcome(pa),
               "passive_t_event_s": pa["t_event"], "full_model_adaptive_peak_pct": full["adaptive"]["peak_error_pct_after_fault_1"],
               "full_model_passive_outcome": C.outcome(full["passive"])}
    verdict = "holds" if (match and C.converged(a) and pa["status"] == "ok") else "not-reproduced"
    ev = (f"Design model: proposed law peaks at {a['peak_error_pct_after_fault_1']:.2f} % after the fault (paper 5.5 %) "
          f"then {C.outcome(a)} (tail {C.tail_error(a):.2g} m); the passive law with K_f read in SI ends in "
          f"{pa['status']} at t = {pa['t_event']:.3g} s (paper: keeps suspension with ~9.0 % error). Full model eq (9): "
          f"proposed {full['adaptive']['peak_error_pct_after_fault_1']:.2f} %, passive {C.outcome(full['passive'])}. "
          f"For comparison, the passive law with {_design(ctx, 'the certified LMI gains of lmi/')} (not the paper's): "
          f"{r['passive_lmi']['peak_error_pct_after_fault_1']:.2f} % and a remaining error of "
          f"{C.tail_error(r['passive_lmi']):.2g} m.")
    details["passive_lmi_peak_pct"] = r["passive_lmi"]["peak_error_pct_after_fault_1"]
    return Outcome(verdict, ev, _with_design(ctx, details))


def check_exp2(ctx: Context) -> Outcome:
    r = _experiment_numbers(ctx, 2)
    a, pa, c1 = r["adaptive"], r["passive"], r["case1"]
    settle_after = a["settling_time_after_fault_s_1"]
    converged_by = 5.0 + settle_after if settle_after == settle_after else math.nan
    match, rows = _number_rows([
        ("proposed: peak error after the fault [%]", a["peak_error_pct_after_fault_1"], PAPER_NUMBERS["exp2_adaptive_error_pct_at_fault"]),
        ("passive: peak error after the fault [%]", pa["peak_error_pct_after_fault_1"] if pa["status"] == "ok" else None,
         PAPER_NUMBERS["exp2_passive_error_pct_at_fault"])])
    c1_settle = c1["settling_time_s_1"]
    timing_ok = (c1_settle <= PAPER_NUMBERS["exp2_liftoff_converge_s"] and converged_by <= PAPER_NUMBERS["exp2_adaptive_converged_by_s"])
    details = {"rows": rows, "case1_settling_time_s": c1_settle, "case2_back_in_2pct_band_at_s": converged_by,
               "adaptive_outcome": C.outcome(a), "passive_outcome": C.outcome(pa), "passive_t_event_s": pa["t_event"]}
    verdict = "holds" if (match and timing_ok and C.converged(a) and pa["status"] == "ok") else "not-reproduced"
    ev = (f"Case 1: within the 2 % band {c1_settle:.3g} s after the command (paper: error -> 0 within 1.1 s). "
          f"Case 2: proposed peak {a['peak_error_pct_after_fault_1']:.2f} % (paper 7.1 %), back in the band at "
          f"{converged_by:.3g} s (paper: ~0 at 9 s), tail {C.tail_error(a):.2g} m; passive (K_f in SI) ends in "
          f"{pa['status']} at t = {pa['t_event']:.3g} s (paper: ~7.8 % error, tracks roughly); with {_design(ctx, 'the LMI gains of lmi/')} "
          f"{r['passive_lmi']['peak_error_pct_after_fault_1']:.2f} %, remaining error {C.tail_error(r['passive_lmi']):.2g} m.")
    return Outcome(verdict, ev, _with_design(ctx, details))


def check_adaptation(ctx: Context) -> Outcome:
    space = ctx.theorem_space()
    mc = ctx.monte_carlo(space)
    scs, ms, ext = mc["scenarios"], mc["metrics"], mc["extended"]
    rel = []
    bad = []

    def zeta_errors(sc, md):
        out = []
        for j, f, mass in ((1, sc.fault_left, sc.plant.m1), (2, sc.fault_right, sc.plant.m2)):
            w = f.degree if f.kind != "none" else 1.0
            out.append(abs(md[f"zeta_hat_final_{j}"] - mass / w) / (mass / w))
        return max(out)

    slow = 0
    tally = ctx.tally("adaptation-estimate", mc, population="trajectories whose error tends to 0")
    far: dict[int, tuple[float, float]] = {}  # sample -> (relative error, longer horizon) to re-run
    for i, m in enumerate(ms):
        ok, md = _final_convergence(m, ext.get(i))
        if not ok:
            continue
        sc = scs[i]
        err = zeta_errors(sc, md)
        rel.append(err)
        if err > T.TOL_ZETA_REL:
            far[i] = (err, T.EXTENDED_FACTOR * md_horizon(sc, md))
        else:
            tally.add(i, False)
    # Asymptotic claim: re-run those over the extended horizon (one batch); still approaching zeta
    # is not a failure.
    longer = ctx.run_at(mc, list(far), [t for _, t in far.values()])
    for i, m2 in longer.items():
        err = far[i][0]
        err2 = zeta_errors(scs[i], m2)  # M_j and varpi_j do not depend on the horizon
        if err2 <= T.TOL_ZETA_REL or err2 <= T.SLOW_DECAY * err:
            slow += 1
            tally.add(i, False)
        else:
            bad.append(i)
            tally.add(i, True)
    pm = _metrics(ctx.experiment(1, 2))
    details = {"converged_trajectories_checked": len(rel), "still_approaching_at_extended_horizon": slow, "max_relative_error": max(rel) if rel else None,
               "over_1e-3": len(set(bad)), "paper_exp1_zeta_hat_final_kg": pm["zeta_hat_final_1"], "paper_exp1_zeta_kg": 700.0}
    verdict = "holds" if not bad else "falsified"
    cex = None
    if bad:
        cex = _counterexample(ctx, "adaptation-estimate", space, [scs[i] for i in bad], "metric", "zeta_hat away from M/varpi")
        if not (cex and cex.get("command")):
            verdict = "holds"
    ev = (f"Of {details['converged_trajectories_checked']} converged sampled trajectories, zeta_hat_j ends within "
          f"{T.TOL_ZETA_REL:g} (relative) of zeta_j = M_j/varpi_j in all but {slow + len(bad)}; {slow} of those are still "
          f"approaching it over {T.EXTENDED_FACTOR:g}x the horizon, {len(bad)} are not. Experiment 1 case 2: "
          f"{pm['zeta_hat_final_1']:.6g} kg vs 700 kg. (At equilibrium gamma = g(1 + (M_h+M_c)/(2M)) != 0, so "
          f"e -> 0 forces varpi zeta_hat = M: no persistent excitation is needed.)")
    return Outcome(verdict, ev, details, cex)


def md_horizon(sc: Scenario, md: dict) -> float:
    """The horizon the deciding metrics ``md`` were computed over."""
    return md["t_event"] if md.get("t_event") == md.get("t_event") and md["t_event"] > sc.solver.t_end else sc.solver.t_end


def check_full_model(ctx: Context) -> Outcome:
    space = ctx.space(FULL)
    out = _convergence_over(ctx, "full-model", space, search=False, extra_scenarios=[
        ctx.experiment(1, 2).with_updates({"model.plant": "full"}), ctx.experiment(2, 2).with_updates({"model.plant": "full"}),
        ctx.experiment(1, 2).with_updates({"model.plant": "full", "full.current_loop": "ideal"})], label="full model,")
    if ctx.law.lyapunov is None:
        return out
    mc = ctx.monte_carlo(space)
    vr = [m["v_max_increase"] for m in mc["metrics"] if not C.infeasible(m)]
    out.details["v_rise_feasible_runs"] = {"count_above_tol": sum(v > T.TOL_V_INCREASE for v in vr), "of": len(vr),
                                          "largest": max(vr) if vr else None}
    out.evidence += (f" On the full model V of eq (23) is no longer monotone: it rose by more than "
                     f"{T.TOL_V_INCREASE:g} in {out.details['v_rise_feasible_runs']['count_above_tol']}/{len(vr)} feasible runs "
                     f"(largest {out.details['v_rise_feasible_runs']['largest']:.2g}); the proof does not cover eq (9), "
                     f"the convergence here is an observation.")
    return out


def check_realistic(ctx: Context) -> Outcome:
    rows = {}
    fails = []
    cases = ((1, 1), (1, 2), (2, 1), (2, 2))
    # Which assumed non-ideality decides the outcome: remove each one in turn (Experiment 1, case 2).
    default = Scenario().to_dict()
    base = ctx.experiment(1, 2)
    removed = {}
    for key in REALISTIC:
        if key == "model.plant":
            continue
        upd = dict(REALISTIC)
        upd[key] = math.inf if default[key] == "inf" else default[key]
        if key == "control.rate_hz":  # the sampled-data extras need a sampled law
            upd.update({"control.delay_steps": 0, "sensor.noise_std": 0.0, "sensor.velocity": "exact"})
        removed[key] = base.with_updates(upd)
    scs = [apply_preset(ctx.experiment(a, b), "realistic") for a, b in cases]
    metrics = evaluate_or_raise(scs + list(removed.values()))  # one batch, on every core
    for (a, b), sc, m in zip(cases, scs, metrics):
        tol = T.TOL_ERROR_M + T.NOISE_SIGMAS * sc.sensor.noise_std
        ok = not C.stopped(m) and C.tail_error(m) <= tol
        rows[f"exp{a}-case{b}"] = {"outcome": C.outcome(m) if not ok else "converged (noise-level tolerance)",
                                   "t_event_s": m["t_event"], "tail_error_m": C.tail_error(m), "tolerance_m": tol,
                                   "peak_error_pct_after_fault": m["peak_error_pct_after_fault_1"], "command": command(sc)}
        if not ok:
            fails.append(f"exp{a}-case{b}")
    ablation = {}
    for key, m in zip(removed, metrics[len(cases):]):
        ablation[key] = {"outcome": C.outcome(m), "t_event_s": m["t_event"],
                         "peak_error_pct_after_fault": m["peak_error_pct_after_fault_1"]}
    decisive = [k for k, v in ablation.items() if v["outcome"] not in ("contact", "drop", "diverged")]
    verdict = "holds" if not fails else "not-reproduced"
    ev = ("Realistic rig model (maglev.presets.REALISTIC: full model, PI chopper, "
          f"{REALISTIC.get('control.rate_hz', 0):g}-Hz sampled law, sensor noise, filtered-derivative velocity, limits; all "
          "assumed, see docs/realism.md): " + "; ".join(
              f"{k} {v['outcome']}" + (f" at {v['t_event_s']:.3g} s" if v['outcome'] in ('contact', 'drop', 'diverged') else "")
              for k, v in rows.items()) + ". "
          + (f"Removing one assumption at a time from Experiment 1 case 2, only removing {', '.join(decisive)} lets it "
             f"survive." if decisive else "No single assumption removed lets Experiment 1 case 2 survive."))
    return Outcome(verdict, ev, {"experiments": rows, "preset": REALISTIC, "ablation_exp1_case2": ablation})


def check_passive(ctx: Context) -> Outcome:
    sc = experiment(1, 2, "passive")
    m = _metrics(sc)
    m0 = _metrics(experiment(1, 1, "passive"))
    details = {"exp1_case2": {"outcome": C.outcome(m), "t_event_s": m["t_event"]},
               "exp1_case1_no_fault": {"outcome": C.outcome(m0), "t_event_s": m0["t_event"]},
               "kf_reading": "i_j = i_hold(x_d) + 1233.1 e_j + 897 de_j/dt (A/m, A s/m)"}
    cex = None
    if C.stopped(m):
        # The oracle does not lift the passive loop off the skids from exactly the rest gap (reported to
        # the core); 0.1 mm below it the two integrators agree, so that start is the fallback candidate.
        off = sc.with_updates({"initial.gap1": sc.plant.rest_gap - 1e-4, "initial.gap2": sc.plant.rest_gap - 1e-4})
        cex = _counterexample(ctx, "passive-kf-baseline", None, [sc, off], "stop", "passive law, K_f read in SI, varpi_1 = 0.5 at 5 s")
    verdict = "falsified" if (cex and cex.get("command")) else ("holds" if m["status"] == "ok" else "not-reproduced")
    ev = (f"With K_f = [1233.1 897] read in SI around the holding current, the passive law ends in {m['status']} at "
          f"t = {m['t_event']:.3g} s under varpi_1 = 0.5 at 5 s, and in {m0['status']} at t = {m0['t_event']:.3g} s "
          f"without any fault: the gains as printed do not stabilise the design model. (The paper gives no units; "
          f"other readings are lmi/'s business.)")
    return Outcome(verdict, ev, details, cex, None)


def check_no_fault_info(ctx: Context) -> Outcome:
    degrees = (0.2, 0.5, 0.9)
    runs = [simulate(ctx.experiment(1, 2).with_updates({"fault_left.degree": d}), record=True) for d in degrees]
    t = runs[0].signals["t"]
    pre = t < 5.0 - 1e-9
    same_pre = all(np.array_equal(r.signals["i_cmd1"][pre], runs[0].signals["i_cmd1"][pre]) for r in runs[1:])
    conv = [C.converged(r.flat) for r in runs]
    verdict = "holds" if (same_pre and all(conv)) else "falsified"
    details: dict[str, Any] = {"identical_before_fault": same_pre, "converged": conv}
    if ctx.paper_law:
        zh = [r.metrics["magnets"][0]["zeta_hat_final"] for r in runs]
        details["zeta_hat_final"] = zh
        ev = (f"The law's inputs are e, de/dt, the other magnet's position, the gap, x_d and its derivatives and zeta_hat; "
              f"varpi enters only the plant. Runs with varpi_1 = {degrees} give bit-identical commands before the fault "
              f"({same_pre}), all converge ({all(conv)}), zeta_hat_1 ends at {[round(z, 3) for z in zh]} kg = 350/varpi_1.")
    else:
        ev = (f"{ctx.law_label} sees the measurements, the reference and its own states only (the kernel's law interface); "
              f"varpi enters only the plant. Runs with varpi_1 = {degrees} give bit-identical commands before the fault "
              f"({same_pre}); converged: {conv}.")
    return Outcome(verdict, ev, details)


def check_superior(ctx: Context) -> Outcome:
    rows = []
    for num in (1, 2):
        a = _metrics(experiment(num, 2))
        row = {"experiment": num, "adaptive": C.outcome(a), "adaptive_peak_pct": a["peak_error_pct_after_fault_1"],
               "adaptive_tail_m": C.tail_error(a)}
        for gains in ("paper", "lmi"):  # "lmi": the passive design (lmi/'s, or verify --gains's)
            p = _metrics(experiment(num, 2, "passive") if gains == "paper" else ctx.passive_design(num, 2))
            row[f"passive_{gains}"] = {"outcome": C.outcome(p), "t_event_s": p["t_event"],
                                       "peak_pct": p["peak_error_pct_after_fault_1"] if not C.stopped(p) else None,
                                       "tail_m": C.tail_error(p) if not C.stopped(p) else None}
        lmi = row["passive_lmi"]
        row["adaptive_better_than_lmi"] = (row["adaptive"] == "converged" and lmi["outcome"] != "contact"
                                           and (lmi["peak_pct"] is None or row["adaptive_peak_pct"] < lmi["peak_pct"])
                                           and (lmi["tail_m"] is None or row["adaptive_tail_m"] < lmi["tail_m"]))
        rows.append(row)
    better = all(r["adaptive_better_than_lmi"] for r in rows)
    verdict = "holds" if better else "falsified"
    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    ev = "; ".join(
        f"Exp {r['experiment']} case 2: adaptive peak {r['adaptive_peak_pct']:.2f} %, tail {r['adaptive_tail_m']:.2g} m; "
        f"passive with {_design(ctx, 'the certified LMI gains (lmi/)')} peak {fmt(r['passive_lmi']['peak_pct'], '.2f')} %, "
        f"tail {fmt(r['passive_lmi']['tail_m'], '.2g')} m; passive with the paper's K_f in SI: "
        f"{r['passive_paper']['outcome']}" for r in rows) + "."
    return Outcome(verdict, ev, _with_design(ctx, {"rows": rows}))


def check_chattering(ctx: Context) -> Outcome:
    rows = {}
    for model in ("simplified", "full"):
        for a, b in ((1, 1), (2, 1), (1, 2), (2, 2)):
            res = simulate(ctx.experiment(a, b).with_updates({"model.plant": model}), record=True)
            rows[f"{model} exp{a}-case{b}"] = C.chattering_index(res.signals["t"], res.signals["i_act1"])
    # The paper says it of Figs 5 and 12: the fault-free cases. The fault cases are reported, not decisive.
    scope = {k: v for k, v in rows.items() if k.endswith("case1")}
    worst = max(scope.values())
    verdict = "holds" if worst <= T.CHATTER_INDEX_MAX else "falsified"
    worst_fault = max(v for k, v in rows.items() if k.endswith("case2"))
    ev = (f"Chattering index (total variation of the coil current over that of its {T.CHATTER_SMOOTH_S * 1e3:g}-ms "
          f"moving average; 1 = smooth) of the left current in Experiments 1 and 2 case 1 (where the paper says it), "
          f"design and full model: max {worst:.3f} (threshold {T.CHATTER_INDEX_MAX}). With the fault (case 2, not "
          f"claimed) the largest is {worst_fault:.3f} (full model: the chopper loop rings after the abrupt fault). "
          f"Continuous-time law; the sampled, noisy rig is the 'realistic-model' claim.")
    return Outcome(verdict, ev, {"chattering_index": rows})


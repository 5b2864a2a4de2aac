"""The registry of the paper's claims (:data:`CLAIMS`) and :func:`run_claims`, which runs their checks.

Each :class:`Claim` has a stable id, the paper's words and where they are, the premises the
paper states, the premises its argument needs but never states (``implicit``), and a check. The
rooms around it, one job each:

* :mod:`verify.profiles` — how hard each check looks (quick, thorough, deep);
* :mod:`verify.context` — what one run's checks share (the Monte Carlo of each space);
* :mod:`verify.decision` — the verdicts and the rules that turn evidence into one;
* :mod:`maglev.asymptotic` — the asymptotic class of a trajectory (converged ... stopped);
* :mod:`verify.counterexamples` — candidates, reduction, oracle confirmation;
* :mod:`verify.claim_checks` — the sixteen checks;
* :mod:`verify.requirements` — each claim's STL requirement (text), :mod:`verify.robustness` —
  its evaluation.

Tolerances are in :mod:`verify.tolerances`; the parameter spaces in :mod:`verify.space`. The
names the tests and the testing API import from here are re-exported below.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable

from maglev import progress as P
from maglev.registry import get_law, only_builtins_registered

from .bounds import claim_bounds
from .claim_checks import (check_adaptation, check_both_actuators, check_chattering, check_exp1_fault,
                           check_exp1_liftoff, check_exp2, check_full_model, check_global, check_lyapunov,
                           check_no_fault_info, check_paper_gains, check_passive, check_realistic, check_sqrt,
                           check_superior, check_theorem1, refused_note)
from . import tolerances as T
from .context import Context
from .drawing import Drawer
from .falsify import active as active_falsifier
from .falsify import using
from .counterexamples import LONGER_LOOK, longer_look_sentence, unconstrained
from .decision import (FEASIBLE, IN_GAP, VERDICTS, Outcome, _final_convergence, _horizon_factor, _longer,
                       _needs_long_look, premise_verdict)
from .profiles import PROFILES, Profile
from .requirements import REQUIREMENTS, Requirement, requirement_formulas, space_formulas
from .robustness import experiment_robustness, formula_margin, requirement_row, space_monitors

__all__ = ["CLAIMS", "BY_ID", "APPLIES_TO", "LAW_CLASSES", "PASSIVE_DESIGN_CLAIMS", "Claim", "not_applicable", "run_claims",
           "Context", "Outcome", "Profile", "PROFILES", "VERDICTS", "FEASIBLE", "IN_GAP", "premise_verdict",
           "REQUIREMENTS", "Requirement", "requirement_formulas", "space_formulas", "space_monitors",
           "formula_margin", "requirement_row", "experiment_robustness", "refused_note", "longer_look_sentence",
           "unconstrained", "LONGER_LOOK"]


@dataclass(frozen=True)
class Claim:
    id: str
    source: str
    statement: str
    premises: tuple[str, ...]
    implicit: tuple[str, ...]
    check: Callable[["Context"], Outcome]



# ---------------------------------------------------------------------------------------------
# The registry
# ---------------------------------------------------------------------------------------------

_THEOREM_PREMISES = ("plant eq (12) with the law's exact copy of its parameters", "constant varpi_j in (0, 1] on one or both sides (eq 18)",
                     "gains k, c, lambda > 0", "x_d satisfying Assumption 1")

CLAIMS: tuple[Claim, ...] = (
    Claim("theorem1-convergence", "Theorem 1, eq (22); contribution (2)",
          "lim e_j = 0 and lim de_j/dt = 0 for j = 1, 2 even if the actuator has a partial failure (eq 18), "
          "for the law (20) with the update law (21)",
          _THEOREM_PREMISES, (FEASIBLE, IN_GAP), check_theorem1),
    Claim("paper-gains-convergence", "Theorem 1 at the gains of Section 5",
          "the same convergence with the paper's own gains k = 200, c = 500, lambda = 4000",
          _THEOREM_PREMISES[:2] + ("k = 200, c = 500, lambda = 4000", _THEOREM_PREMISES[3]), (FEASIBLE, IN_GAP), check_paper_gains),
    Claim("both-actuators", "Theorem 1 / Section 4.2 (ESM right module)",
          "the closed loop converges when both actuators have partial failures (varpi_1, varpi_2 in (0, 1])",
          _THEOREM_PREMISES, (FEASIBLE, IN_GAP), check_both_actuators),
    Claim("lyapunov-decrease", "eqs (23), (25)",
          "dV/dt = -k s1^2 - k s2^2 <= 0, so V is non-increasing along trajectories (between fault events)",
          _THEOREM_PREMISES, (FEASIBLE,), check_lyapunov),
    Claim("sqrt-feasibility", "eq (20) (used by eq 25, never stated)",
          "the current law i = [delta^2 zeta_hat gamma / kappa]^(1/2) is real-valued along the trajectories the theorem speaks of",
          _THEOREM_PREMISES, (), check_sqrt),
    Claim("global-stability", "Section 6 (Conclusions)",
          "the entire closed-loop system is globally asymptotically stable",
          ("plant eq (12)", "paper's gains", "constant target (Assumption 1 holds)"), (), check_global),
    Claim("exp1-liftoff", "Section 5, Figs 4-5",
          "the proposed suspension controller can reach the target air gap position within 0.5 s without overshooting "
          "and the error of the air gap tends to 0. The control current is smooth and there is no phenomenon of chattering",
          ("Experiment 1 case 1: 20 mm at rest, target 12 mm from 2 s, no fault",), ("smooth lift-off command",), check_exp1_liftoff),
    Claim("exp1-fault", "Section 5, Figs 6-10",
          "passive FTC: air gap error about 9.0 % at 5 s, cannot eliminate the steady-state error; proposed: only a "
          "5.5 % error at 5 s, followed by a gradual convergence of the error tending to 0",
          ("Experiment 1 case 2: varpi_1 = 0.5 at 5 s",), (), check_exp1_fault),
    Claim("exp2-tracking", "Section 5, Figs 11-17",
          "the error tends to 0 within 1.1 s after the suspension instruction; with the fault the passive error is about "
          "7.8 % and the proposed 7.1 % at 5 s, basically tending to 0 at 9 s",
          ("Experiment 2: x_d = 0.012 + 0.002 sin(2t) m, varpi_1 = 0.5 at 5 s",), (), check_exp2),
    Claim("adaptation-estimate", "Section 4.1, Figs 10 and 17",
          "zeta_hat_j, the adaptive estimate containing fault information, converges to zeta_j = M_j / varpi_j",
          _THEOREM_PREMISES, (), check_adaptation),
    Claim("full-model", "Remark 1; contribution (2)",
          "the design and stability of the controller are proved without any linearization approximation (checked on the "
          "full model eq (9) with coil dynamics, not only on the design model eq (12))",
          ("full model eq (9), coil resistance restored, PI chopper loop (full.* defaults, assumed)", "paper's gains"),
          (FEASIBLE, IN_GAP), check_full_model),
    Claim("realistic-model", "Section 5 (hardware experiments)",
          "the method can indeed compensate for partial actuator failure in practice (on a realistic model of the rig)",
          ("maglev.presets.REALISTIC (assumed rig: sampled law, noise, chopper limits)",), (), check_realistic),
    Claim("passive-kf-baseline", "eq (27), Section 5",
          "the traditional passive FTC with K_f = [1233.1 897] can still maintain the suspension state under varpi_1 = 0.5",
          ("K_f read in SI around the holding current (maglev.params.Passive)",), (), check_passive),
    Claim("no-fault-information", "contribution (1); Section 6",
          "the proposed method does not need to know the fault information of the actuator",
          _THEOREM_PREMISES, (), check_no_fault_info),
    Claim("superior-to-passive", "contribution (3); Section 6",
          "the proposed method shows superior control performance against partial actuator failure (vs the passive FTC)",
          ("Experiments 1 and 2, case 2",), ("the passive baseline as read here",), check_superior),
    Claim("no-chattering", "Section 5 (Figs 5, 12)",
          "the control current is smooth (relatively smooth) without the phenomenon of chattering",
          ("continuous-time law on the paper's experiments",), (), check_chattering),
)

BY_ID = {c.id: c for c in CLAIMS}

#: Which laws each claim applies to, in one place:
#:
#: * ``paper-law``: a statement about the paper's law itself (its gains, eq 20's square root, V of
#:   eq 23, the figures its experiments report, its comparison with the passive baseline); runs
#:   only for a law tagged ``paper-law`` (the built-in ``adaptive``);
#: * ``any``: a property any suspension law can be asked to have (convergence after a fault at
#:   its own defaults, with both actuators faulty, from any initial state, on the full model,
#:   on the realistic rig, without fault information, without chattering); runs for every law;
#: * ``estimate``: a statement about an adaptive estimate ``zeta_hat`` of M_j / varpi_j; runs for
#:   laws tagged ``estimate``.
APPLIES_TO: dict[str, str] = {
    "theorem1-convergence": "paper-law", "paper-gains-convergence": "any", "both-actuators": "any",
    "lyapunov-decrease": "paper-law", "sqrt-feasibility": "paper-law", "global-stability": "any",
    "exp1-liftoff": "paper-law", "exp1-fault": "paper-law", "exp2-tracking": "paper-law",
    "adaptation-estimate": "estimate", "full-model": "any", "realistic-model": "any",
    "passive-kf-baseline": "paper-law", "no-fault-information": "any", "superior-to-passive": "paper-law",
    "no-chattering": "any",
}
LAW_CLASSES = ("paper-law", "any", "estimate")

#: The claims that hold the paper's law against the passive design (lmi/'s certified gains, or
#: the gains document of ``verify --gains FILE``) besides the paper's printed K_f. With another
#: law under test, a gains document sets the law's own gains only if that law is the passive one.
PASSIVE_DESIGN_CLAIMS = ("exp1-fault", "exp2-tracking", "superior-to-passive")


def not_applicable(claim_id: str, controller: str) -> str | None:
    """Why claim ``claim_id`` does not apply to law ``controller`` (None if it does)."""
    kind = APPLIES_TO[claim_id]
    if kind == "any":
        return None
    law = get_law(controller)
    if kind in law.tags:
        return None
    if kind == "paper-law":
        return f"a statement about the paper's law (eqs 19-21, its gains and reported figures); {controller!r} is not tagged paper-law"
    return f"a statement about an adaptive estimate zeta_hat of M_j/varpi_j; {controller!r} has none (not tagged estimate)"


def run_claims(ids: list[str] | None, profile: Profile, out_dir=None, figures: bool = True,
               controller: str = "adaptive", progress: Callable[[str], None] | None = None,
               done: Callable[[dict], None] | None = None, engine=None,
               passive_gains: dict[str, float] | None = None, gains_label: str | None = None) -> tuple[list[dict], dict]:
    """Run the checks of ``ids`` (all if None) that apply to ``controller``; return one
    JSON-ready row per claim run, and run info (with the claims skipped and why).
    ``progress(claim id)`` is called before each check, ``done(row)`` after it.

    ``engine``: what evaluates the Monte Carlo points (a :class:`verify.deep.DeepEngine` for
    the deep profile; None: in memory). Each row's ``bounds`` (verify/bounds.py) say how many
    sampled trajectories its verdict rests on and the failure probability they still allow.

    ``passive_gains``: ``passive.*`` settings of a gains document (named ``gains_label`` in the
    evidence) that replace the certified LMI design of lmi/ wherever it runs: the passive design
    of :data:`PASSIVE_DESIGN_CLAIMS`, and the law under test when it is the passive law."""
    ctx = Context(profile, out_dir, figures, controller, engine=engine, passive_gains=passive_gains,
                  gains_label=gains_label)
    ahead = _ahead(ids, controller, engine, ctx.drawer.background)
    with ctx.drawer, Drawer(background=bool(ahead)) as beside:
        started = {cid: beside.submit(_claim_ahead, os.getpid(), cid, profile, out_dir, figures, controller, passive_gains,
                                      gains_label, T.as_dict(), active_falsifier()) for cid in ahead}
        rows, skipped, t0 = _run_checks(ctx, ids, controller, progress, done, started)
        ctx.drawer.finish()  # every figure on disk before the report that names it is written
    info = {"profile": profile.name, "simulations": ctx.simulations, "seconds": round(time.time() - t0, 1),
            "sampler": profile.sampler, "monte_carlo_samples": dict(profile.mc),
            **({"monte_carlo_integration": {k: v.describe() for k, v in profile.integration.items()}}
               if profile.integration else {}),
            "controller": controller, "law": ctx.law.description or controller, "law_origin": ctx.law.origin,
            "skipped": skipped}
    return rows, info


#: Claims run from the start by a second worker process while the parent runs the rest (quick
#: and thorough profiles, two usable cores or more), in this order: the worker runs them one after
#: the other, and the parent takes each row in its place in the report. full-model and
#: realistic-model share nothing with the other claims (their own space, on the full plant; the
#: paper's experiments): spent mostly on one core (the full model's oracle confirmation, its
#: classifications). paper-gains-convergence shares its space's Monte Carlo record with
#: sqrt-feasibility, later in the report: the worker hands the records it computed back with the
#: row and the parent adopts them (:meth:`verify.context.Context.adopt`), so nothing is run twice
#: and the report counts what one process counts. Without it the parent ran about 60 % of a quick
#: run's claim time, the worker 40 % (claims.json's seconds).
AHEAD = ("paper-gains-convergence", "full-model", "realistic-model")


def _ahead(ids, controller: str, engine, background: bool) -> tuple[str, ...]:
    """Which of :data:`AHEAD` this run starts ahead. Only in a report run with figures on two
    cores or more (``background``: the figure worker's own condition) of a built-in law, with no
    other registered in this process (the worker finds a built-in law by its name; a law from
    outside, or a test's monkeypatch, would not be there, nor its parameter section, which every
    scenario's dump lists), and neither for the deep profile (its checkpointed engine is the
    parent's) nor when it is the only claim run."""
    chosen = [c.id for c in CLAIMS if (ids is None or c.id in ids) and not_applicable(c.id, controller) is None]
    get_law(controller)  # registered now, if it is a law from outside
    if engine is not None or not background or len(chosen) < 2 or not only_builtins_registered():
        return ()
    return tuple(c for c in AHEAD if c in chosen)


def _claim_ahead(parent: int, claim_id: str, profile: Profile, out_dir, figures: bool, controller: str, passive_gains,
                 gains_label, tolerances: dict[str, float], falsifier: str) -> tuple[dict, int, list[dict], dict]:
    """In the second worker: claim ``claim_id``'s row (as :func:`_run_checks` makes it), the
    simulations it ran, the claims it skipped, and what it computed that later claims share
    (:meth:`verify.context.Context.shared`); with the parent's tolerances and falsifier.
    Batches use threads here and figures are drawn here (no pools inside the worker)."""
    if os.getpid() != parent:  # in the worker (not the parent's own run of it, its worker gone)
        os.environ["MAGLEV_VERIFY_NO_RUNNER"] = "1"
        os.environ["MAGLEV_VERIFY_ONE_PROCESS"] = "1"
        P.configure(quiet=True)  # the parent reports the claim when it takes its row
    ctx = Context(profile, out_dir, figures, controller, passive_gains=passive_gains, gains_label=gains_label)
    overrides = {k: v for k, v in tolerances.items() if k in T.OVERRIDABLE}
    with T.overridden(**overrides), using(falsifier):
        rows, skipped, _ = _run_checks(ctx, [claim_id], controller, None, None)
    return rows[0], ctx.simulations, skipped, ctx.shared()


def _run_checks(ctx: Context, ids, controller: str, progress, done,
                started: dict | None = None) -> tuple[list[dict], list[dict], float]:
    """The checks of :func:`run_claims`, in the registry's order: the rows, the claims skipped
    and why, and the start time. ``started``: claim id -> the handle of its row computed by the
    second worker (:func:`_claim_ahead`), taken in its place in the order."""
    rows = []
    skipped = []
    t0 = time.time()
    for claim in CLAIMS:
        if ids is not None and claim.id not in ids:
            continue
        why = not_applicable(claim.id, controller)
        if why is not None:
            skipped.append({"id": claim.id, "applies_to": APPLIES_TO[claim.id], "reason": why})
            continue
        if progress is not None:
            progress(claim.id)
        if started and claim.id in started:
            row, sims, _, shared = Drawer.result(started[claim.id])
            ctx.simulations += sims
            ctx.adopt(shared)
            rows.append(row)
            if done is not None:
                done(row)
            continue
        t = time.time()
        out = claim.check(ctx)
        cex = out.counterexample if (out.counterexample and out.counterexample.get("command")) else None
        rows.append({"id": claim.id, "source": claim.source, "statement": claim.statement,
                     "premises": list(claim.premises), "implicit_premises": list(claim.implicit),
                     "verdict": out.verdict, "premise_needed": out.premise, "evidence": out.evidence,
                     "details": out.details, "counterexample": cex, "applies_to": APPLIES_TO[claim.id],
                     "unconfirmed_candidates": (out.counterexample or {}).get("unconfirmed") if not cex else None,
                     "requirement": requirement_row(claim.id, ctx),
                     "seconds": round(time.time() - t, 2)})
        rows[-1]["bounds"] = claim_bounds(ctx, claim.id, out.details)
        if done is not None:
            done(rows[-1])
    return rows, skipped, t0


"""Each claim's temporal requirement in Signal Temporal Logic, as text (verify/stl.py parses it;
docs/verify-stl.md).

Written once here, over the recorded signals (maglev.simulate.signal_names, the derived v_rise,
the aliases feas1/feas2), with the named constants of verify.stl.SYMBOLS. ``formula`` is the
requirement as the paper states it, over one trajectory (a mapping label -> formula where the
claim is checked on several named trajectories); ``premised`` is the claim with those of its
implicit premises that are formulas, as an antecedent; ``space`` is the verify space its
trajectories are drawn from (``fixed``: coordinates the claim pins); a claim without a formula
says why in ``note``. The kernel's monitors compute each formula's robustness
(:mod:`verify.robustness`); the falsifiers and hypothesis's ``target`` optimise it.

This module is low in verify: it imports no other verify module, so the STL machinery can read
the formulas without importing the checks.
"""

from __future__ import annotations

from dataclasses import dataclass

from maglev.experiments import experiment
from maglev.params import Scenario
from maglev.presets import apply_preset


@dataclass(frozen=True)
class Requirement:
    formula: str | dict | None
    space: str | None = None
    premised: str | None = None
    fixed: dict | None = None
    note: str = ""
    #: For a claim checked on the paper's experiments rather than over a space: formula name
    #: (as requirement_formulas names it) -> the (label, scenario factory) pairs it is evaluated
    #: on, the trajectories the claim's check simulates; claims.md shows each robustness.
    on: dict | None = None


def _on_experiment(number: int, case: int, law: str = "adaptive", preset: str | None = None):
    """(label, factory) of one of the paper's experiments (with a realism preset)."""
    def build() -> Scenario:
        sc = experiment(number, case, law)
        if preset is None:
            return sc

        return apply_preset(sc, preset)
    tail = f", {preset} preset" if preset else ""
    who = "" if law == "adaptive" else f"{law} law, "
    return (f"{who}Experiment {number} case {case}{tail}", build)


_CONV = "always[T - w : T]((abs(z1 - x_d) <= TOL_ERROR_M) and (abs(z2 - x_d) <= TOL_ERROR_M))"
_FEAS = "always((feas1 >= 0) and (feas2 >= 0))"
_V = "always(v_rise <= TOL_V_INCREASE)"


def _about(pct: str, side: int = 1) -> str:
    """The error after the fault peaks at 'about' the paper's percentage (REPORTED_REL)."""
    e = f"abs(z{side} - x_d)"
    return (f"eventually[t_f : T]({e} >= (1 - REPORTED_REL) * {pct} / 100 * x_d) and "
            f"always[t_f : T]({e} <= (1 + REPORTED_REL) * {pct} / 100 * x_d)")


REQUIREMENTS: dict[str, Requirement] = {
    "theorem1-convergence": Requirement(_CONV, "theorem", f"{_FEAS} implies {_CONV}",
                                        note="the premise 'in the gap' is not a formula: a stop is located at its "
                                             "threshold, so 'gap > min_gap' has robustness ~0 at contact"),
    "paper-gains-convergence": Requirement(_CONV, "paper-gains", f"{_FEAS} implies {_CONV}"),
    "both-actuators": Requirement(_CONV, "theorem", f"{_FEAS} implies {_CONV}", fixed={"sides": "both"}),
    "lyapunov-decrease": Requirement(_V, "theorem", f"{_FEAS} implies {_V}",
                                     note="v_rise is V minus its least value since the constant-fault segment "
                                          "started (a derived signal); the kernel's own resolution of V is not in it"),
    "sqrt-feasibility": Requirement(_FEAS, "paper-gains"),
    "global-stability": Requirement(_CONV, "global"),
    "exp1-liftoff": Requirement(
        "eventually[t_cmd : t_cmd + exp1_liftoff_reach_s]((abs(z1 - target) <= band * target) and "
        "(abs(z2 - target) <= band * target)) and always[t_cmd : T]((z1 >= target - OVERSHOOT_PCT / 100 * "
        f"(x_start - target)) and (z2 >= target - OVERSHOOT_PCT / 100 * (x_start - target))) and {_CONV}",
        note="on Experiment 1 case 1; the smoothness of the current is the chattering index, not a formula",
        on={"exp1-liftoff": (_on_experiment(1, 1),)}),
    "exp1-fault": Requirement(
        {"proposed, Experiment 1 case 2": f"{_about('exp1_adaptive_error_pct_at_fault')} and {_CONV}",
         "passive, Experiment 1 case 2": _about("exp1_passive_error_pct_at_fault")},
        on={"exp1-fault/proposed, Experiment 1 case 2": (_on_experiment(1, 2),),
            "exp1-fault/passive, Experiment 1 case 2": (_on_experiment(1, 2, "passive"),)}),
    "exp2-tracking": Requirement(
        {"proposed, Experiment 2 case 1": "always[t_cmd + exp2_liftoff_converge_s : T]((abs(z1 - x_d) <= band * "
                                          "target) and (abs(z2 - x_d) <= band * target))",
         "proposed, Experiment 2 case 2": f"{_about('exp2_adaptive_error_pct_at_fault')} and "
                                          "always[exp2_adaptive_converged_by_s : T](abs(z1 - x_d) <= band * target)",
         "passive, Experiment 2 case 2": _about("exp2_passive_error_pct_at_fault")},
        on={"exp2-tracking/proposed, Experiment 2 case 1": (_on_experiment(2, 1),),
            "exp2-tracking/proposed, Experiment 2 case 2": (_on_experiment(2, 2),),
            "exp2-tracking/passive, Experiment 2 case 2": (_on_experiment(2, 2, "passive"),)}),
    "adaptation-estimate": Requirement(
        f"{_CONV} implies always[T : T]((abs(zeta_hat1 * varpi1 - M1) <= TOL_ZETA_REL * M1) and "
        "(abs(zeta_hat2 * varpi2 - M2) <= TOL_ZETA_REL * M2))", "theorem",
        note="|zeta_hat - M/varpi| / (M/varpi) = |zeta_hat varpi - M| / M; the check also re-runs slow estimates "
             "over a longer horizon, which no single trace can say"),
    "full-model": Requirement(_CONV, "full-model", f"{_FEAS} implies {_CONV}"),
    "realistic-model": Requirement(
        "always[T - w : T]((abs(z1 - x_d) <= TOL_ERROR_M + NOISE_SIGMAS * noise) and "
        "(abs(z2 - x_d) <= TOL_ERROR_M + NOISE_SIGMAS * noise))",
        note="on the four experiments with maglev.presets.REALISTIC; the tolerance includes the sensor noise",
        on={"realistic-model": tuple(_on_experiment(a, b, preset="realistic")
                                     for a, b in ((1, 1), (1, 2), (2, 1), (2, 2)))}),
    "passive-kf-baseline": Requirement(
        "always[t_f : T]((abs(z1 - x_d) <= (1 + REPORTED_REL) * exp1_passive_error_pct_at_fault / 100 * x_d) and "
        "(abs(z2 - x_d) <= (1 + REPORTED_REL) * exp1_passive_error_pct_at_fault / 100 * x_d))",
        note="'maintain the suspension state' read as: after the fault each magnet stays within the error the paper "
             "reports for the passive law (about 9.0 %, at most 1.2 x 9.0 % of x_d); a run that stops is held "
             "where it stopped",
        on={"passive-kf-baseline": (_on_experiment(1, 2, "passive"),)}),
    "no-fault-information": Requirement(
        None, note="a property of pairs of trajectories (the commands before the fault do not depend on varpi): a "
                   "hyperproperty, outside STL over one trajectory"),
    "superior-to-passive": Requirement(
        None, note="compares two trajectories (adaptive and passive law): a hyperproperty, outside STL over one "
                   "trajectory"),
    "no-chattering": Requirement(
        None, note="the chattering index is a ratio of total variations of the whole current signal, not a "
                   "temporal-logic property (verify.checks.chattering_index)"),
}


def requirement_formulas(claim_id: str) -> dict[str, str]:
    """The named formulas of a claim: its id for the formula as stated (or 'id/label' for each
    named trajectory), 'id/premised' for the premised one."""
    req = REQUIREMENTS[claim_id]
    out: dict[str, str] = {}
    if isinstance(req.formula, dict):
        out.update({f"{claim_id}/{label}": f for label, f in req.formula.items()})
    elif req.formula:
        out[claim_id] = req.formula
    if req.premised:
        out[f"{claim_id}/premised"] = req.premised
    return out


def space_formulas(space_name: str) -> dict[str, str]:
    """Every formula over the trajectories of a space (the Monte Carlo of that space monitors them)."""
    out: dict[str, str] = {}
    for cid, req in REQUIREMENTS.items():
        if req.space == space_name:
            out.update(requirement_formulas(cid))
    return out



# ---------------------------------------------------------------------------------------------
# What each formula is to its claim
# ---------------------------------------------------------------------------------------------
#
# A formula over one finite trace either IS the claim (a property of every instant of the horizon,
# or a time the paper itself gives: one violating trace refutes the claim) or a BOUNDED PROXY of it
# (the claim is about a limit, and the formula asks |e| <= TOL_ERROR_M over the last window of the
# space's horizon: a run that converges slowly violates the proxy and not the claim, which the
# check judges by the run's asymptotic class, maglev/asymptotic.py).

THE_CLAIM = "the claim"
PROXY = "bounded proxy"

_LIMIT_PROXY = ("|e| <= TOL_ERROR_M over the last window of the space's horizon stands for lim e = 0 (eq 22): a "
                "slow run violates it and not the claim, which claims.md judges by each run's asymptotic class")
_PREMISED_PROXY = (_LIMIT_PROXY + "; the antecedent is the premise 'feasible' (the premise 'in the gap' is not a "
                   "formula: a stop falsifies this row and violates a premise in claims.md)")
_READINGS: dict[str, tuple[str, str]] = {
    "lyapunov-decrease": (THE_CLAIM, "V non-increasing at every instant, as eq (25) states it without its premise: "
                                     "the rises are where the sqrt argument is < 0, so claims.md holds it under the "
                                     "premise 'feasible'"),
    "lyapunov-decrease/premised": (THE_CLAIM, "the same, where the law is feasible throughout (the premise claims.md names)"),
    "sqrt-feasibility": (THE_CLAIM, "the square root's argument >= 0 at every instant"),
    "adaptation-estimate": (PROXY, "zeta_hat within TOL_ZETA_REL of M/varpi at the horizon stands for its limit; "
                                   "claims.md re-runs slow estimates over a longer horizon"),
    "exp1-liftoff": (THE_CLAIM, "the paper's own time (within 0.5 s) and 'without overshooting' are the claim; its "
                                "last conjunct is a bounded proxy of 'the error tends to 0'"),
    "exp1-fault/proposed, Experiment 1 case 2": (THE_CLAIM, "'about 5.5 %' is the claim; the last conjunct is a "
                                                            "bounded proxy of 'tending to 0'"),
    "exp1-fault/passive, Experiment 1 case 2": (THE_CLAIM, "'about 9.0 %' after the fault"),
    "exp2-tracking/proposed, Experiment 2 case 1": (THE_CLAIM, "the paper's own time: within 1.1 s of the command"),
    "exp2-tracking/proposed, Experiment 2 case 2": (THE_CLAIM, "'about 7.1 %' and the paper's own time, 'basically "
                                                               "tending to 0 at 9 s'"),
    "exp2-tracking/passive, Experiment 2 case 2": (THE_CLAIM, "'about 7.8 %' after the fault"),
    "realistic-model": (PROXY, "|e| within the noise-level tolerance at the horizon stands for 'can compensate in "
                               "practice'"),
    "passive-kf-baseline": (THE_CLAIM, "'maintain the suspension state' after the fault, at every instant of the horizon"),
}


def formula_reading(name: str) -> tuple[str, str]:
    """Whether the formula ``name`` (as :func:`requirement_formulas` names it) is its claim or a
    bounded proxy of it, and why in one clause."""
    if name in _READINGS:
        return _READINGS[name]
    cid, _, part = name.partition("/")
    if cid not in REQUIREMENTS:  # a formula of one's own (verify --formula): what it is to a claim is the user's
        return "a formula of one's own", "not one of the claims' requirements"
    if REQUIREMENTS[cid].formula == _CONV:  # the convergence claims: theorem, both sides, gains, global, full model
        return PROXY, (_PREMISED_PROXY if part == "premised" else _LIMIT_PROXY)
    raise KeyError(f"no reading registered for formula {name!r}")

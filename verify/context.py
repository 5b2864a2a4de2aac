"""What the checks of one ``verify`` run share (:class:`Context`): the profile, the law under
test, the Monte Carlo sample of each space with its re-runs of slow trajectories, the tallies
behind the bounds, the output directory."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from maglev.experiments import experiment
from maglev.params import Scenario
from maglev.registry import get_law
from maglev.seeds import streams

from . import checks as C
from . import tolerances as T
from .bounds import Tally
from .corpus import corpus_points
from .drawing import Drawer
from .decision import FEASIBLE, _needs_long_look, limit_of_run
from .evaluate import classify_all, evaluate
from .profiles import PROFILES, Profile
from .robustness import space_monitors
from .space import PAPER, THEOREM, Space, discrepancy
from maglev.asymptotic import Classification, classify_scenario


#: What :meth:`Context._classify_ahead`'s note gives limit_of_run while it only collects scenarios.
_NOTED = Classification("undecided", "noted, classified ahead")

#: The law a gains document (``maglev-ftc lmi --out FILE``) holds the gains of (maglev.cli.GAINS_LAW).
GAINS_LAW = "passive"


def scenario_key(sc: Scenario) -> str:
    """A scenario as a key: its parameters as sorted JSON (equal keys, the same simulation)."""
    return json.dumps(sc.to_dict(), sort_keys=True, default=str)


class Context:
    """What the checks share within one run: the profile, the law under test, Monte Carlo
    caches, the output dir."""

    def __init__(self, profile: Profile, out_dir=None, figures: bool = True, controller: str = "adaptive",
                 engine=None, passive_gains: dict[str, float] | None = None, gains_label: str | None = None):
        self.profile = profile
        #: ``passive.*`` settings of a gains document (``verify --gains FILE``), or None: the
        #: passive design the comparison claims run, and the passive law under test, use them
        #: instead of the certified LMI design of lmi/ (docs/verify.md, "A design of one's own")
        self.passive_gains = dict(passive_gains) if passive_gains else None
        self.gains_label = gains_label
        self.out_dir = out_dir
        self.figures = figures and out_dir is not None
        self.controller = controller
        self.law = get_law(controller)
        self._mc: dict[tuple[str, str], dict[str, Any]] = {}
        self.simulations = 0
        #: evaluates points of a space (verify.deep.DeepEngine for the deep profile; None: in memory)
        self.engine = engine
        #: claim id -> the per-sample tallies its verdict rests on (verify.bounds)
        self.tallies: dict[str, list[Tally]] = {}
        #: scenario (as JSON) -> its asymptotic class (maglev.asymptotic.Classification)
        self._classes: dict[str, Any] = {}
        #: draws the figures beside the checks (verify.drawing); run_claims collects them
        self.drawer = Drawer(background=None if self.figures else False)

    # -- the law under test ----------------------------------------------------------------------
    @property
    def paper_law(self) -> bool:
        """Whether the law under test is the paper's (its spaces with the paper's gains apply)."""
        return "paper-law" in self.law.tags

    def space(self, space: Space) -> Space:
        """``space`` with this run's law: a space of any law runs it; a paper-law space (it has
        the paper law's gains as coordinates) is only ever used with the paper's law."""
        if space.laws == "any":
            return self._with_law_gains(space.with_controller(self.controller))
        if not self.paper_law:
            raise ValueError(f"space {space.name!r} is the paper's law's; law {self.controller!r} cannot use it")
        return space

    def theorem_space(self) -> Space:
        """Theorem 1's setting for this law: the theorem space (gains drawn) for the paper's
        law, the paper-gains space (the law's own defaults) for any other."""
        return THEOREM if self.paper_law else self._with_law_gains(PAPER.with_controller(self.controller))

    def experiment(self, number: int, case: int) -> Scenario:
        """One of the paper's experiments, with this run's law at its own defaults (the passive
        law: at the gains document's gains when one is given)."""
        # passive_gains="lmi": the passive law's defaults (the paper's printed K_f is the
        # passive-kf-baseline claim's, not the law's own)
        sc = experiment(number, case, self.controller, passive_gains="lmi")
        return sc.with_updates(self.law_gains) if self.law_gains else sc

    # -- the passive design the comparison claims run ------------------------------------------
    @property
    def law_gains(self) -> dict[str, float]:
        """The gains document's settings when the law under test is the passive law; else none."""
        return self.passive_gains if (self.passive_gains and self.controller == GAINS_LAW) else {}

    def _with_law_gains(self, space: Space) -> Space:
        if not self.law_gains:
            return space
        from dataclasses import replace

        build, gains = space.build, self.law_gains
        return replace(space, build=lambda point: build(point).with_updates(gains))

    def passive_design(self, number: int, case: int, base: Scenario | None = None) -> Scenario:
        """Experiment ``number`` case ``case`` with the passive law at the designed gains the
        comparison claims hold the adaptive law against: the certified LMI design of lmi/, or
        the gains document of ``verify --gains``. (The paper's printed K_f is another run:
        ``experiment(..., "passive")``, and stays the paper's whatever the design.)"""
        sc = experiment(number, case, GAINS_LAW, base, passive_gains="lmi")
        return sc.with_updates(self.passive_gains) if self.passive_gains else sc

    @property
    def passive_design_label(self) -> str:
        """How the evidence names the passive design of :meth:`passive_design`."""
        return f"the gains of {self.gains_label}" if self.passive_gains else "the certified LMI gains of lmi/"

    @property
    def law_label(self) -> str:
        return "the paper's law" if self.paper_law else f"law {self.controller!r}"

    @property
    def defaults_label(self) -> str:
        return "paper's gains" if self.paper_law else f"{self.controller}'s default parameters"

    @property
    def feasible_premise(self) -> str:
        f = self.law.feasibility
        return FEASIBLE if self.paper_law else f"the law's feasibility margin {f} stays >= 0 (the command exists)"

    @property
    def infeasible_label(self) -> str:
        f = self.law.feasibility
        if self.paper_law:
            return "a negative sqrt argument"
        return f"the law infeasible ({f} < 0)" if f else "the law infeasible"

    # -- Monte Carlo over a space, with the extended-horizon re-run of slow trajectories -------
    def monte_carlo(self, space: Space) -> dict[str, Any]:
        key = (space.name, space.controller)
        if key in self._mc:
            return self._mc[key]
        space = space.with_integration(self.profile.integration.get(space.name))
        n = self.profile.mc[space.name]
        ss = streams(self.profile.root_seed, len(PROFILES["quick"].mc) + 1)
        idx = list(self.profile.mc).index(space.name)
        U = space.sample(n, ss[idx], self.profile.sampler)
        disc = discrepancy(U)
        extra = corpus_points(space.name)  # hard cases found by deeper searches (verify/corpus.py)
        if extra:
            U = np.vstack([U, np.asarray(extra)])
        if self.engine is None:
            scs = [space.scenario(u) for u in U]
            ms = evaluate(scs, monitors=space_monitors(space.name, self.law))  # with the robustness of its formulas
        else:  # the deep profile's checkpointed engine: metrics only (no STL robustness at 1e5 samples)
            scs, ms = self.engine.points(space, U)
        self.simulations += len(scs)
        slow = [i for i, m in enumerate(ms) if C.outcome(m) == "slow"][: self.profile.max_extended]
        rec = {"space": space, "U": U, "scenarios": scs, "metrics": ms,
               "n": n, "slow_capped": max(0, sum(C.outcome(m) == "slow" for m in ms) - len(slow)),
               "sampler": self.profile.sampler, "discrepancy": disc}
        ext = self._rerun(rec, slow, T.EXTENDED_FACTOR)
        # Second look for runs that were still decaying, too slowly to halve (T.LONG_FACTOR).
        again = [i for i in ext if _needs_long_look(ms[i], ext[i])]
        ext.update({i: {**m, "_long": True} for i, m in self._rerun(rec, again, T.LONG_FACTOR).items()})
        rec["extended"] = ext
        self._mc[key] = rec
        return rec

    def shared(self) -> dict[str, dict]:
        """What this context computed that another claim's check reuses: the Monte Carlo record
        of each space (with its re-runs and limits) and the asymptotic classes, for
        :meth:`adopt` in another process's context."""
        return {"mc": dict(self._mc), "classes": dict(self._classes)}

    def adopt(self, shared: dict[str, dict]) -> None:
        """Take another context's :meth:`shared` (a claim run in the second worker, verify.claims.
        AHEAD) as computed here: a later check finds the records and classes cached instead of
        running them again. Each is the same function of the same points in either process; what
        this context has computed itself already is kept."""
        for key, rec in shared["mc"].items():
            self._mc.setdefault(key, rec)
        for key, cls in shared["classes"].items():
            self._classes.setdefault(key, cls)

    def _rerun(self, rec: dict, which: list[int], factor: float) -> dict[int, dict]:
        """Metrics of sample i of the Monte Carlo record ``rec`` for each i in ``which``, over
        ``factor`` times its horizon."""
        scs = rec["scenarios"]
        return self.run_at(rec, which, [factor * scs[i].solver.t_end for i in which])

    def run_at(self, rec: dict, which: list[int], t_ends: list[float]) -> dict[int, dict]:
        """Metrics of sample i of the Monte Carlo record ``rec`` run to ``t_ends[k]`` for the
        k-th i in ``which`` (one batch; through the engine's checkpoints for the deep profile)."""
        if not which:
            return {}
        self.simulations += len(which)
        if self.engine is None:
            scs = rec["scenarios"]
            return dict(zip(which, evaluate([scs[i].with_updates({"solver.t_end": t})
                                             for i, t in zip(which, t_ends)])))
        _, ms = self.engine.points(rec["space"], rec["U"][list(which)], t_ends=list(t_ends))
        return {i: ms[k] for k, i in enumerate(which)}

    def classify(self, sc: Scenario):
        """The asymptotic class of ``sc`` over its own horizon (:func:`maglev.asymptotic.classify_scenario`),
        simulated once per scenario and run."""
        key = scenario_key(sc)
        if key not in self._classes:
            self.simulations += 1
            self._classes[key] = classify_scenario(sc, T.TOL_ERROR_M)[0]
        return self._classes[key]

    def _classify_ahead(self, rec: dict) -> None:
        """Classify at once, on every core, each sample of ``rec`` whose limit needs its recorded
        signals (:func:`verify.decision.limit_of_run`'s last branch), so that :meth:`limit` finds
        them cached. Which samples need it is told by asking limit_of_run itself with a
        ``classify`` that only notes the scenario; each class is then the same function of the
        same scenario as one at a time (verify.evaluate.classify_all). At 10^5 samples the
        thousands of classifications one after the other held the deep profile for hours on one
        core (the global space's, measured: ~4 h forecast for the whole run)."""
        wanted: dict[str, Scenario] = {}

        def note(sc: Scenario):
            wanted.setdefault(scenario_key(sc), sc)
            return _NOTED

        scs, ms, ext = rec["scenarios"], rec["metrics"], rec["extended"]
        for i in range(len(ms)):
            limit_of_run(scs[i], ms[i], ext.get(i), note)
        todo = [(k, sc) for k, sc in wanted.items() if k not in self._classes]
        if not todo:
            return
        self.simulations += len(todo)
        for (k, _), cls in zip(todo, classify_all([sc for _, sc in todo], T.TOL_ERROR_M)):
            self._classes[k] = cls

    def limit(self, rec: dict, i: int) -> dict:
        """What sample i of the Monte Carlo record ``rec`` says about lim e = 0
        (:func:`verify.decision.limit_of_run`)."""
        if "limits" not in rec:
            self._classify_ahead(rec)
        lim = rec.setdefault("limits", {})
        if i not in lim:
            lim[i] = limit_of_run(rec["scenarios"][i], rec["metrics"][i], rec["extended"].get(i), self.classify)
        return lim[i]

    def tally(self, claim_id: str, rec: dict, population: str = "every sample of the space") -> Tally:
        """A new per-sample tally of ``claim_id`` over the Monte Carlo record ``rec``."""
        t = Tally(rec["space"].name, rec["n"], rec["sampler"], population, discrepancy=rec["discrepancy"], record=rec)
        self.tallies.setdefault(claim_id, []).append(t)
        return t

    def figure_path(self, claim_id: str):
        from pathlib import Path

        return Path(self.out_dir) / f"counterexample-{claim_id}.png"

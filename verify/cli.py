"""``maglev-ftc verify``: run the claim checks and print the verdict table.

``--profile quick`` (the README's main job; the committed run's time is in its claims.json), ``thorough`` or ``deep``
(>= 10^5 samples per space through :mod:`verify.deep`, resumable with ``--resume``, on a Dask
cluster with ``--scheduler``, ``--samples N`` per space to measure its cost at a smaller size);
``--sampler sobol|uniform`` draws the Monte Carlo points (scrambled Sobol by default); ``--only
ID`` restricts to some claims; ``--controller LAW`` runs the claims that apply to another law (a
registered name, an entry point, ``package.module:NAME`` or ``file.py:NAME``) and lists the
ones skipped, with why; ``--json`` prints the document; ``--out DIR`` receives claims.md,
claims.json and one figure per counterexample and per failure region. Without ``--out``:
``./results/verify`` of the current directory (``.../thorough``, ``.../deep`` for those
profiles, ``.../controller-<law>`` for another law), and a partial run (``--only`` a subset)
goes to its own ``partial-<ids>`` subdirectory. A partial report says so (``"partial": true``
and the selection) and never replaces a complete one; figures of claims the run did not
produce are removed from the directory the report owns.

``--gains FILE`` (a design document of ``maglev-ftc lmi --out FILE``) replaces the certified LMI
design of lmi/ by the file's gains wherever verify runs it: the passive design the comparison
claims hold the paper's law against (:data:`verify.claims.PASSIVE_DESIGN_CLAIMS`) and, with
``--controller passive``, the law under test; the paper's printed K_f stays the paper's. Such a run
is partial (``partial-gains-<file>-<hash>/``) and its provenance names the file and its SHA-256.

``--falsifier de|psytaliro|psytaliro:uniform|psytaliro:annealing`` chooses the search the
claims' falsification checks run (the built-in differential evolution, or PSY-TaLiRo's
optimisers: ``pip install -e '.[stl]'``); ``--compare-falsifiers`` runs them all on every claim
formula that has a space and writes falsifiers.md and falsifiers.json (docs/verify-stl.md);
``--formula STL --space NAME`` falsifies a formula of one's own over a space.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from maglev.cli import parse_fail_on
from maglev.output import read_earlier_json

from . import html as page
from .drawing import _background_wanted


def register(subparsers) -> None:
    from maglev import progress

    from .falsify import FALSIFIERS
    from .space import SPACES

    p = subparsers.add_parser(
        "verify", help="check the paper's claims; print the verdict table",
        description="Run the checks of the paper's claims and print the verdict table; write claims.md, claims.json,\n"
                    "index.html and one figure per counterexample. Without --out: ./results/verify (thorough: .../thorough,\n"
                    "another law: .../controller-<law>); a partial run (--only a subset) goes to partial-<ids>/ there,\n"
                    "says so in its report and never replaces a complete report.\n\n"
                    "exit codes: 0 the report was written (whatever the verdicts, unless --fail-on lists one); 1 a\n"
                    "claim's verdict is one of --fail-on; 2 bad input (one line on stderr); 130 interrupted.",
        epilog=("examples:\n  maglev-ftc verify\n"
                "  maglev-ftc verify --controller mypkg.laws:MINE --fail-on falsified   # a CI gate\n"
                "  maglev-ftc verify --gains g.json --only superior-to-passive   # g.json: maglev-ftc lmi --out g.json"))
    p.add_argument("--profile", choices=("quick", "thorough", "deep"), default="quick",
                   help="sampling effort: quick (the main job; results/verify/claims.json records its time), thorough, or deep (>= 1e5 samples per "
                        "space, resumable; see docs/verify-bounds.md) (default: quick)")
    p.add_argument("--sampler", choices=("sobol", "uniform"), default=None,
                   help="how the Monte Carlo points are drawn: scrambled Sobol or independent uniform "
                        "(default: the profile's, sobol)")
    p.add_argument("--resume", action="store_true",
                   help="deep profile: keep the finished chunks of an interrupted run of the same points and code, "
                        "after 16 of their rows simulated again match (default: off)")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="deep profile: run the chunks on a Dask cluster, e.g. tcp://host:8786 (default: local workers)")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help="deep profile: Monte Carlo samples per space (default: 100000)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="deep profile: local worker processes (default: all usable cores)")
    p.add_argument("--only", nargs="+", metavar="ID", default=None,
                   help="run only these claim ids, see --list (default: all; a subset is a partial report)")
    p.add_argument("--list", action="store_true",
                   help="list the claim ids (and which laws they apply to) and exit (default: off)")
    p.add_argument("--list-constants", action="store_true",
                   help="list the signals and named constants an STL formula may use, and exit (default: off)")
    p.add_argument("--controller", metavar="LAW", default="adaptive",
                   help="the law whose claims are checked; claims that do not apply to it are skipped and "
                        "listed (default: adaptive, the paper's)")
    p.add_argument("--gains", metavar="FILE", default=None,
                   help="a design document written by 'maglev-ftc lmi --out FILE': its passive gains replace the "
                        "certified LMI design of lmi/ in the claims that compare the paper's law with the passive "
                        "one (exp1-fault, exp2-tracking, superior-to-passive; the paper's printed K_f stays) and, "
                        "with --controller passive, are the law's gains in every claim; a partial run, its file and "
                        "SHA-256 in the provenance (default: lmi/'s design)")
    p.add_argument("--json", action="store_true", help="print the result document as JSON, no progress bar (default: a table)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (default: ./results/verify of the current directory; see above)")
    p.add_argument("--falsifier", choices=FALSIFIERS, default="de",
                   help="the search of the falsification checks: de (built-in differential evolution), "
                        "psytaliro (PSY-TaLiRo's dual annealing), psytaliro:uniform, psytaliro:annealing (default: de)")
    p.add_argument("--compare-falsifiers", action="store_true",
                   help="run the built-in search and PSY-TaLiRo's optimisers on every claim formula with a space; "
                        "write falsifiers.md and falsifiers.json, ARCH-COMP style (default: off)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="runs per falsifier and formula, with --compare-falsifiers or --formula (default: 10; --formula 3)")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="simulations per run, with --compare-falsifiers or --formula (default: 300; --formula 100)")
    p.add_argument("--long-factor", type=float, default=None, metavar="F",
                   help="look at a slowly decaying run over F times its horizon instead of the default "
                        "(verify/tolerances.py LONG_FACTOR): strength of evidence, how many converging runs are "
                        "seen converged; a verdict on a limit reads the run's asymptotic class, not this horizon; "
                        "a partial report (default: 16)")
    p.add_argument("--formula", metavar="STL", default=None,
                   help="falsify this formula over --space with --falsifier, see docs/verify-stl.md (default: none)")
    p.add_argument("--space", choices=sorted(SPACES), default=None,
                   help="the space --formula quantifies over (default: none)")
    p.add_argument("--fail-on", metavar="VERDICT[,VERDICT]", default=None,
                   help="exit 1 when any claim run has one of these verdicts (falsified, not-reproduced, "
                        "holds-under-premises), after writing the report as usual (default: exit 0 whatever the verdicts)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_verify)


#: The verdicts ``--fail-on`` accepts, and the exit code when a claim has one of them.
VERDICTS = ("falsified", "not-reproduced", "holds-under-premises")
EXIT_FAIL_ON = 1


def _fail_on(text: str | None) -> frozenset[str]:
    return parse_fail_on(text, VERDICTS)


def _positive(value, flag: str, default: int) -> int:
    from maglev.errors import UsageError

    if value is None:
        return default
    if value < 1:
        raise UsageError(f"{flag}: must be a positive integer, got {value}")
    return value


def _default_out(profile: str, controller: str, partial: dict | None):
    """``./results/verify[/thorough][/controller-<law>][/partial-<ids>]``."""
    import re

    from maglev import output

    out = output.default_out_dir("verify")
    if profile != "quick":
        out = out / profile
    if controller != "adaptive":
        out = out / ("controller-" + re.sub(r"[^A-Za-z0-9_.-]+", "_", controller).strip("_"))
    return output.partial_dir(out, partial) if partial else out


def _figure_names() -> set[str]:
    """Every figure name verify may write into its output directory: one counterexample per
    claim, one failure-region figure per claim and space."""
    from .claims import BY_ID
    from .space import SPACES

    return ({f"counterexample-{cid}.png" for cid in BY_ID}
            | {f"failures-{cid}-{sp}.png" for cid in BY_ID for sp in SPACES})


def _written_figures(doc: dict) -> set[str]:
    """The figures of this report: its counterexamples' and its failure regions'."""
    from pathlib import Path

    out = {Path(c["counterexample"]["figure"]).name for c in doc["claims"]
           if c["counterexample"] and c["counterexample"]["figure"]}
    for c in doc["claims"]:
        for sp in (c.get("bounds") or {}).get("spaces", []):
            fig = (sp.get("failure_region") or {}).get("figure")
            if fig:
                out.add(fig)
    return out


def _selection(chosen: list[str], applicable: list[str], long_factor: float, gains: dict | None) -> dict | None:
    """What makes a run partial (None: the complete report of its profile and law): a subset of
    the claims, another --long-factor, or another passive design than the committed one
    (--gains, named by its file and hash): each goes to its own ``partial-...`` directory."""
    from pathlib import Path

    from . import tolerances as T

    partial: dict = {}
    if set(chosen) != set(applicable):
        partial["only"] = chosen
    if long_factor != T.LONG_FACTOR:
        partial["long_factor"] = long_factor
    if gains is not None:
        partial["gains"] = f"{Path(gains['file']).name}-{gains['sha256'][:12]}"
    return partial or None


def _gains(args) -> dict:
    """What ``--gains FILE`` gives the run: the ``passive.*`` settings of the design document,
    the file and the SHA-256 of its bytes (the provenance), and how the evidence names it; a
    UsageError naming --gains for a bad file or a law it cannot set."""
    from maglev.cli import GAINS_LAW, read_gains_file
    from maglev.errors import UsageError

    from .claims import PASSIVE_DESIGN_CLAIMS

    if args.controller not in ("adaptive", GAINS_LAW):
        raise UsageError(f"--gains conflicts with --controller {args.controller}: a gains document holds the gains "
                         f"of the {GAINS_LAW} law (eq 27); with the paper's law it sets the passive design the "
                         "comparison claims use")
    if args.compare_falsifiers or args.formula:
        raise UsageError("--gains: not with --compare-falsifiers or --formula (they use the paper's law)")
    if args.profile == "deep" and args.controller == GAINS_LAW:
        # the deep engine's workers and checkpoints know a space by its name and law, not by gains
        raise UsageError("--gains with --controller passive: not with --profile deep (its checkpointed spaces "
                         "carry the law's default gains); use --profile quick or thorough")
    settings, sha = read_gains_file(args.gains, "--gains")
    return {"file": args.gains, "sha256": sha, "settings": settings,
            "used_by": ("every claim run (the law under test)" if args.controller == GAINS_LAW else
                        "the passive design of " + ", ".join(PASSIVE_DESIGN_CLAIMS)),
            "label": f"{args.gains} (sha256 {sha[:12]})"}


def _cmd_verify(args) -> int:
    from dataclasses import replace

    from maglev import output, progress
    from maglev.errors import UsageError
    from maglev.registry import get_law

    from .claims import APPLIES_TO, BY_ID, CLAIMS, PASSIVE_DESIGN_CLAIMS, PROFILES, _ahead, not_applicable, run_claims
    from . import tolerances as T
    from .falsify import using
    from .report import document, write

    fail_on = _fail_on(args.fail_on)
    if fail_on and (args.list or args.list_constants or args.compare_falsifiers or args.formula):
        raise UsageError("--fail-on: only with a run of the claims (not with --list, --list-constants, "
                         "--compare-falsifiers or --formula)")
    deep = args.profile == "deep"
    for flag, given in (("--resume", args.resume), ("--scheduler", args.scheduler), ("--jobs", args.jobs),
                        ("--samples", args.samples)):
        if given and not deep:
            raise UsageError(f"{flag} conflicts with --profile {args.profile}: only the deep profile takes it")
    for flag, v in (("--jobs", args.jobs), ("--samples", args.samples)):
        if v is not None and v < 1:
            raise UsageError(f"{flag}: must be a positive integer, got {v}")
    if args.list and (args.only or args.json or args.out is not None or args.profile != "quick"
                      or args.controller != "adaptive"):
        raise UsageError("--list conflicts with --only/--json/--out/--profile/--controller: it only lists the claims")
    if args.list:
        for c in CLAIMS:
            print(f"{c.id:26s} {APPLIES_TO[c.id]:10s} {c.source}")
        return 0
    if args.list_constants:
        from maglev.params import Scenario

        from . import stl

        print("signals (the paper's law; another law has its own states and diagnostics):")
        print("  " + ", ".join(stl.signals_of(Scenario().law)))
        print("named constants:")
        for name, (_, meaning) in sorted(stl.SYMBOLS.items()):
            print(f"  {name:34s} {meaning}")
        return 0
    get_law(args.controller)  # an unknown or broken law: exit 2 naming it, before any work
    if args.only:
        unknown = [i for i in args.only if i not in BY_ID]
        if unknown:
            raise UsageError(f"--only: unknown claim id {unknown[0]!r} (allowed: {', '.join(BY_ID)})")
    if (args.seeds is not None or args.budget is not None) and not (args.compare_falsifiers or args.formula):
        raise UsageError("--seeds/--budget: only with --compare-falsifiers or --formula")
    if args.space and not args.formula:
        raise UsageError("--space: only with --formula")
    if args.controller != "adaptive" and (args.compare_falsifiers or args.formula):
        raise UsageError("--controller: not with --compare-falsifiers or --formula (they use the paper's law)")
    gains = _gains(args) if args.gains is not None else None
    if args.long_factor is not None:
        lo, hi = T.OVERRIDABLE["LONG_FACTOR"]
        if not (math.isfinite(args.long_factor) and lo < args.long_factor <= hi):
            raise UsageError(f"--long-factor: must be a number in ({lo:g}, {hi:g}], got {args.long_factor:g}")
        if args.compare_falsifiers or args.formula:
            raise UsageError("--long-factor: not with --compare-falsifiers or --formula (their formulas look at one "
                             "horizon)")
    if args.compare_falsifiers:
        return _compare(args)
    if args.formula:
        return _formula(args)
    applicable = [c.id for c in CLAIMS if not_applicable(c.id, args.controller) is None]
    if args.only and not set(args.only) & set(applicable):
        raise UsageError(f"--only conflicts with --controller {args.controller}: none of "
                         f"{', '.join(args.only)} applies to that law (see --list)")
    chosen = [i for i in applicable if args.only is None or i in args.only]
    if gains is not None and args.controller == "adaptive" and not set(chosen) & set(PASSIVE_DESIGN_CLAIMS):
        raise UsageError(f"--gains: none of the claims run uses the passive design (those that do: "
                         f"{', '.join(PASSIVE_DESIGN_CLAIMS)}; or give --controller passive)")
    long_factor = T.LONG_FACTOR if args.long_factor is None else args.long_factor
    partial = _selection(chosen, applicable, long_factor, gains)
    out_dir = output.check_out_dir(args.out if args.out is not None else _default_out(args.profile, args.controller,
                                                                                       partial), "--out")
    output.refuse_partial_over_complete(out_dir, "claims.json", partial is not None)
    profile = PROFILES[args.profile]
    if args.sampler:
        profile = replace(profile, sampler=args.sampler)
    if args.samples:
        profile = replace(profile, mc={name: args.samples for name in profile.mc})
    design = ({"passive_gains": gains["settings"], "gains_label": gains["label"]} if gains is not None else {})
    try:
        # the claims a second worker runs while the parent runs the rest: run_claims' own decision
        beside = () if deep else _ahead(args.only, args.controller, None, _background_wanted())
        with (output.locked(out_dir, "verify"), _ClaimsBar(chosen, _last_times(out_dir, profile.name, chosen), beside) as bar,
              using(args.falsifier),
              T.overridden(LONG_FACTOR=long_factor)):
            if deep:
                from .deep import DeepEngine, load_average

                load0 = load_average()
                def note(text: str) -> None:
                    print(f"maglev-ftc verify: {text}", file=sys.stderr, flush=True)

                with DeepEngine(str(out_dir), resume=args.resume, n_jobs=args.jobs, scheduler=args.scheduler,
                                root_seed=profile.root_seed, log=note) as engine:
                    rows, info = run_claims(args.only, profile, out_dir=str(out_dir), controller=args.controller,
                                            progress=bar.start, done=bar.done, engine=engine, **design)
                info["deep"] = {**engine.info(), "load_average_at_start": load0, "load_average_at_end": load_average()}
            else:
                rows, info = run_claims(args.only, profile, out_dir=str(out_dir), controller=args.controller,
                                        progress=bar.start, done=bar.done, **design)
            info["falsifier"] = args.falsifier
            if gains is not None:
                info["gains"] = {k: v for k, v in gains.items() if k != "label"}
            doc = document(rows, info)
            doc["partial"] = partial is not None
            doc["selection"] = partial
            write(doc, out_dir)
            # index.html from the JSON just written (provenance included), as `python3 -m verify.html` makes it
            page.write(json.loads((out_dir / "claims.json").read_text()), out_dir)
            for path in output.remove_stale(out_dir, _figure_names(), _written_figures(doc)):
                progress.say(f"verify: removed {path} (a figure this run did not produce)")
    except KeyboardInterrupt as err:   # SIGINT, or SIGTERM as maglev.errors.Interrupted
        _mark_incomplete(output, out_dir, getattr(err, "signal_name", "SIGINT"), deep)
        raise
    (out_dir / INCOMPLETE).unlink(missing_ok=True)
    failing = [c["id"] for c in doc["claims"] if c["verdict"] in fail_on]
    code = 0
    if failing:
        print(f"maglev-ftc verify: {len(failing)} claim(s) with a verdict in --fail-on {args.fail_on}: "
              f"{', '.join(failing)}: exit {EXIT_FAIL_ON}", file=sys.stderr)
        code = EXIT_FAIL_ON
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
        return code
    print(f"{'claim':26s} {'verdict':22s} evidence")
    for c in doc["claims"]:
        print(f"{c['id']:26s} {c['verdict']:22s} {c['evidence'][:150]}{'...' if len(c['evidence']) > 150 else ''}")
        if c["counterexample"]:
            print(f"{'':26s} counterexample: {c['counterexample']['command']}")
    for sk in info["skipped"]:
        print(f"{sk['id']:26s} {'skipped':22s} {sk['reason']}")
    print(f"\n{info['simulations']} simulations in {info['seconds']:g} s (profile {info['profile']}, falsifier "
          f"{args.falsifier}); wrote {out_dir}/claims.md, claims.json and index.html" + (" (a partial report)" if partial else ""))
    return code



#: The file that marks a verify output directory whose last run was stopped (removed by the next
#: run that completes); as a study's (studies.study.INCOMPLETE).
INCOMPLETE = "INCOMPLETE"


def _mark_incomplete(output, out_dir, why: str, deep: bool) -> None:
    """A stopped run may have written counterexample and failure figures beside the claims.md,
    claims.json and index.html of an earlier complete run, or of none: say so in the directory,
    unless the run left nothing in it (a directory it created is then removed, as before).
    ``output`` is maglev.output (imported on use by the command, for its start-up)."""
    try:
        if not any(p.name != output.LOCK_NAME for p in out_dir.iterdir()):
            return
        again = " (--resume keeps the deep profile's finished chunks)" if deep else ""
        output.atomic_write_text(out_dir / INCOMPLETE, (
            f"This directory's last verify run was stopped ({why}) before it wrote its report: figures here may "
            f"be from that run, while claims.md, claims.json and index.html (if any) are from an earlier complete "
            f"one. Run the same command again to complete it{again}.\n"))
    except OSError:
        pass   # a full disk, a removed directory: the stop line still says what happened


def _compare(args) -> int:
    from maglev import output

    from . import falsifiers as FZ
    from .psytaliro import require

    require()
    from .stl import _import_rtamt

    _import_rtamt()  # the report names RTAMT's semantics; its version goes into the provenance
    out_dir = output.check_out_dir(args.out if args.out else output.default_out_dir("verify"), "--out")
    with output.locked(out_dir, "verify --compare-falsifiers"):
        doc = FZ.compare(seeds=_positive(args.seeds, "--seeds", FZ.DEFAULT_SEEDS),
                         budget=_positive(args.budget, "--budget", FZ.DEFAULT_BUDGET), only=args.only,
                         log=FZ.log_to_stderr)
        paths = FZ.write(doc, out_dir)
    if args.json:
        print(json.dumps(output.to_jsonable({k: v for k, v in doc.items() if k != "runs"}), indent=2))
    else:
        print(FZ.markdown(doc))
        print(f"wrote {paths[1]}, {paths[0].name} and {len(paths) - 2} counterexample records")
    return 0


def _formula(args) -> int:
    from maglev import output
    from maglev.errors import UsageError

    from . import falsifiers as FZ
    from . import stl
    from .space import SPACES

    if not args.space:
        raise UsageError("--formula: give the space it quantifies over with --space (allowed: "
                         f"{', '.join(sorted(SPACES))})")
    space = SPACES[args.space]
    try:
        formula = stl.parse(args.formula)
        stl.check_signals(formula, space.scenario(space.nominal_u()).law)
    except UsageError as err:  # the parser names the formula; the user typed the flag
        raise UsageError(f"--formula: {str(err).removeprefix('formula: ')}") from None
    if args.falsifier.startswith("psytaliro"):
        from .psytaliro import require

        require()
    target = FZ.Target("user", "formula", formula.text, space, space.name)
    doc = FZ.compare(seeds=_positive(args.seeds, "--seeds", 3), budget=_positive(args.budget, "--budget", 100),
                     falsifiers=[args.falsifier], targets_=[target])
    r = doc["rows"][0]
    if args.out:
        out_dir = output.check_out_dir(args.out, "--out")
        FZ.write(doc, out_dir)
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
        return 0
    print(f"formula: {formula.text}\nspace: {space.name}; falsifier: {FZ.LABELS.get(args.falsifier, args.falsifier)}; "
          f"{doc['seeds']} runs x {doc['budget']} simulations")
    print(f"{'run':>4s} {'falsified':>9s} {'sims':>6s} {'time s':>8s} {'robustness':>12s} {'confirmed':>9s}  input")
    for k, run in enumerate(doc["runs"]):
        print(f"{k:4d} {str(run['falsified']):>9s} {run['simulations'] or '-':>6} {run['time']:8.2f} "
              f"{FZ._num(run['robustness']):>12s} {str(run['confirmed']):>9s}  {run['input']}")
    print(f"falsification rate {r['falsification_rate']:.2f}, confirmed by the oracle {r['confirmed_rate']:.2f}, "
          f"median simulations to falsify {r['median_simulations_to_falsify']}")
    for run in doc["runs"]:
        if run["record"]:
            print(f"replay: {run['record']['command']}")
            break
    return 0


def _last_times(out_dir, profile: str, chosen: list[str]) -> tuple[dict[str, float], float] | None:
    """Each chosen claim's seconds and the wall time of the report in ``out_dir`` that this run
    replaces, if it is of the same profile and times every chosen claim (for a default run: the
    committed one); else None. Read as data, and only as the remaining-time estimate's prior: an
    unreadable, oversized or odd report is no estimate, never an error."""
    doc = read_earlier_json(Path(out_dir) / "claims.json")
    try:
        if doc["run"]["profile"] != profile:
            return None
        wall = float(doc["run"]["seconds"])
        times = {r["id"]: float(r["seconds"]) for r in doc["claims"] if r["id"] in chosen}
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
    if set(times) != set(chosen) or not all(math.isfinite(t) and t >= 0 for t in [wall, *times.values()]):
        return None
    return (times, wall) if wall > 0 and sum(times.values()) > 0 else None


class _ClaimsBar:
    """One bar over the claims with the running verdict counts (a bar on a terminal, a line at
    most every 10 s into a pipe or a file, and one every 10 s while a claim works; see
    :mod:`maglev.progress`); the simulation batches of each claim have their own
    (:mod:`verify.evaluate`).

    The claims differ in cost by 10^3, so off a terminal the time left is estimated from the
    last report's times (``last``, :func:`_last_times`), not from the count: the last run's wall
    time in proportion to the claims left, at this run's pace over the claims done (before the
    first is done: the last wall time less the time elapsed, while positive). The claims
    ``beside`` (those of :data:`verify.claims.AHEAD` this run starts ahead) count for nothing: a
    second worker runs them while the parent runs the others, so their time is not the wall
    time's (counted, a quick run's estimate at 50 s said 0:44 left of 9 s). Without a last
    report: the count's estimate."""

    def __init__(self, chosen: list[str], last: tuple[dict[str, float], float] | None = None,
                 beside: tuple[str, ...] = ()):
        from maglev import progress

        self._progress = progress
        if last is not None:
            times = {i: (0.0 if i in beside else t) for i, t in last[0].items()}
            last = (times, last[1]) if sum(times.values()) > 0 else None
        self._last = last
        self._done: list[str] = []
        self.bar = progress.bar(len(chosen), "claims", unit="claim", heartbeat=True,
                                estimate=self._left if last is not None else None)
        self.counts: dict[str, int] = {}

    def _left(self, elapsed: float) -> float | None:
        times, wall = self._last
        total = sum(times.values())
        done = sum(times[i] for i in self._done)
        if done <= 0:
            return wall - elapsed if wall > elapsed else None
        return elapsed * (total - done) / done

    def start(self, claim_id: str) -> None:
        self.bar.set_description_str(f"claim {claim_id}")
        self._progress.say(f"verify: {claim_id} ...")

    def done(self, row: dict) -> None:
        self._done.append(row["id"])
        self.counts[row["verdict"]] = self.counts.get(row["verdict"], 0) + 1
        # the counts first: off a terminal the update may print the line that shows them
        self.bar.set_postfix_str(", ".join(f"{v} {k}" for k, v in sorted(self.counts.items())), refresh=False)
        self.bar.update(1)
        self._progress.say(f"verify: {row['id']}: {row['verdict']} ({row['seconds']:g} s)")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bar.set_description_str("claims", refresh=False)
        self.bar.close()
        return False

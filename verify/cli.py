"""``maglev-ftc verify``: run the claim checks and print the verdict table.

``--profile quick`` (the README's main job, <= 3 min on 2 cores) or ``thorough``; ``--only ID``
restricts to some claims; ``--controller LAW`` runs the claims that apply to another law (a
registered name, an entry point, ``package.module:NAME`` or ``file.py:NAME``) and lists the
ones skipped, with why; ``--json`` prints the document; ``--out DIR`` (default results/verify,
results/verify/controller-<law> for another law) receives claims.md, claims.json and one figure
per counterexample.

``--falsifier de|psytaliro|psytaliro:uniform|psytaliro:annealing`` chooses the search the
claims' falsification checks run (the built-in differential evolution, or PSY-TaLiRo's
optimisers: ``pip install -e '.[stl]'``); ``--compare-falsifiers`` runs them all on every claim
formula that has a space and writes falsifiers.md and falsifiers.json (docs/verify-stl.md);
``--formula STL --space NAME`` falsifies a formula of one's own over a space.
"""

from __future__ import annotations

import json


def register(subparsers) -> None:
    from .falsify import FALSIFIERS
    from .space import SPACES

    p = subparsers.add_parser("verify", help="check the paper's claims; print the verdict table")
    p.add_argument("--profile", choices=("quick", "thorough"), default="quick")
    p.add_argument("--only", nargs="+", metavar="ID", default=None, help="claim ids (see --list)")
    p.add_argument("--list", action="store_true", help="list the claim ids (and which laws they apply to) and exit")
    p.add_argument("--list-constants", action="store_true",
                   help="list the signals and named constants an STL formula may use, and exit")
    p.add_argument("--controller", metavar="LAW", default="adaptive",
                   help="the law whose claims are checked (default: adaptive, the paper's); claims that do "
                        "not apply to it are skipped and listed")
    p.add_argument("--json", action="store_true", help="print the result document as JSON")
    p.add_argument("--out", metavar="DIR", default=None, help="output directory (default: results/verify)")
    p.add_argument("--falsifier", choices=FALSIFIERS, default="de",
                   help="the search of the falsification checks: de (built-in differential evolution, default), "
                        "psytaliro (PSY-TaLiRo's dual annealing), psytaliro:uniform, psytaliro:annealing")
    p.add_argument("--compare-falsifiers", action="store_true",
                   help="run the built-in search and PSY-TaLiRo's optimisers on every claim formula with a space; "
                        "write falsifiers.md and falsifiers.json (ARCH-COMP style)")
    p.add_argument("--seeds", type=int, default=None, metavar="N",
                   help="runs per falsifier and formula (--compare-falsifiers, --formula; default 10)")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="simulations per run (--compare-falsifiers, --formula; default 300)")
    p.add_argument("--formula", metavar="STL", default=None,
                   help="falsify this formula over --space with --falsifier (see docs/verify-stl.md)")
    p.add_argument("--space", choices=sorted(SPACES), default=None, help="the space --formula quantifies over")
    p.set_defaults(func=_cmd_verify)


def _positive(value, flag: str, default: int) -> int:
    from maglev.errors import UsageError

    if value is None:
        return default
    if value < 1:
        raise UsageError(f"{flag}: must be a positive integer, got {value}")
    return value


def _cmd_verify(args) -> int:
    import re

    from maglev import output
    from maglev.errors import UsageError
    from maglev.registry import get_law

    from .claims import APPLIES_TO, BY_ID, CLAIMS, PROFILES, run_claims
    from .falsify import using
    from .report import document, write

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
    if args.compare_falsifiers:
        return _compare(args)
    if args.formula:
        return _formula(args)
    default = output.repo_root() / "results" / "verify"
    if args.controller != "adaptive":
        default = default / ("controller-" + re.sub(r"[^A-Za-z0-9_.-]+", "_", args.controller).strip("_"))
    out_dir = args.out or str(default)
    with using(args.falsifier):
        rows, info = run_claims(args.only, PROFILES[args.profile], out_dir=out_dir, controller=args.controller)
    info["falsifier"] = args.falsifier
    doc = document(rows, info)
    write(doc, out_dir)
    if args.json:
        print(json.dumps(output.to_jsonable(doc), indent=2))
        return 0
    print(f"{'claim':26s} {'verdict':22s} evidence")
    for c in doc["claims"]:
        print(f"{c['id']:26s} {c['verdict']:22s} {c['evidence'][:150]}{'...' if len(c['evidence']) > 150 else ''}")
        if c["counterexample"]:
            print(f"{'':26s} counterexample: {c['counterexample']['command']}")
    for sk in info["skipped"]:
        print(f"{sk['id']:26s} {'skipped':22s} {sk['reason']}")
    print(f"\n{info['simulations']} simulations in {info['seconds']:g} s (profile {info['profile']}, falsifier "
          f"{args.falsifier}); wrote {out_dir}/claims.md and claims.json")
    return 0


def _compare(args) -> int:
    from maglev import output

    from . import falsifiers as FZ
    from .psytaliro import require

    require()
    from .stl import _import_rtamt

    _import_rtamt()  # the report names RTAMT's semantics; its version goes into the provenance
    out_dir = output.check_out_dir(args.out, "--out") if args.out else output.repo_root() / "results" / "verify"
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
    formula = stl.parse(args.formula)
    stl.check_signals(formula, space.scenario(space.nominal_u()).law)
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

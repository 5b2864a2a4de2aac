"""``maglev-ftc verify``: run the claim checks and print the verdict table.

``--profile quick`` (the README's main job, <= 3 min on 2 cores), ``thorough`` or ``deep``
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
produce are removed from the directory the report owns."""

from __future__ import annotations

import json


def register(subparsers) -> None:
    from maglev import progress

    p = subparsers.add_parser(
        "verify", help="check the paper's claims; print the verdict table",
        description="Run the checks of the paper's claims and print the verdict table; write claims.md, claims.json\n"
                    "and one figure per counterexample. Without --out: ./results/verify (thorough: .../thorough,\n"
                    "another law: .../controller-<law>); a partial run (--only a subset) goes to partial-<ids>/ there,\n"
                    "says so in its report and never replaces a complete report.",
        epilog=("examples:\n  maglev-ftc verify\n  maglev-ftc verify --only exp1-liftoff global-stability\n"
                "  maglev-ftc verify --profile deep --samples 4096 --resume"))
    p.add_argument("--profile", choices=("quick", "thorough", "deep"), default="quick",
                   help="sampling effort: quick (<= 3 min on 2 cores), thorough, or deep (>= 1e5 samples per "
                        "space, resumable; see docs/verify-bounds.md) (default: quick)")
    p.add_argument("--sampler", choices=("sobol", "uniform"), default=None,
                   help="how the Monte Carlo points are drawn: scrambled Sobol or independent uniform "
                        "(default: the profile's, sobol)")
    p.add_argument("--resume", action="store_true",
                   help="deep profile: keep the finished chunks of an interrupted run of the same points and code "
                        "(default: off)")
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
    p.add_argument("--controller", metavar="LAW", default="adaptive",
                   help="the law whose claims are checked; claims that do not apply to it are skipped and "
                        "listed (default: adaptive, the paper's)")
    p.add_argument("--json", action="store_true", help="print the result document as JSON, no progress bar (default: a table)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output directory (default: ./results/verify of the current directory; see above)")
    progress.add_arguments(p)
    p.set_defaults(func=_cmd_verify)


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


def _cmd_verify(args) -> int:
    from dataclasses import replace

    from maglev import output, progress
    from maglev.errors import UsageError
    from maglev.registry import get_law

    from .claims import APPLIES_TO, BY_ID, CLAIMS, PROFILES, not_applicable, run_claims
    from .report import document, write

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
    get_law(args.controller)  # an unknown or broken law: exit 2 naming it, before any work
    if args.only:
        unknown = [i for i in args.only if i not in BY_ID]
        if unknown:
            raise UsageError(f"--only: unknown claim id {unknown[0]!r} (allowed: {', '.join(BY_ID)})")
    applicable = [c.id for c in CLAIMS if not_applicable(c.id, args.controller) is None]
    if args.only and not set(args.only) & set(applicable):
        raise UsageError(f"--only conflicts with --controller {args.controller}: none of "
                         f"{', '.join(args.only)} applies to that law (see --list)")
    chosen = [i for i in applicable if args.only is None or i in args.only]
    partial = {"only": chosen} if args.only and set(chosen) != set(applicable) else None
    out_dir = output.check_out_dir(args.out if args.out is not None else _default_out(args.profile, args.controller,
                                                                                       partial), "--out")
    output.refuse_partial_over_complete(out_dir, "claims.json", partial is not None)
    profile = PROFILES[args.profile]
    if args.sampler:
        profile = replace(profile, sampler=args.sampler)
    if args.samples:
        profile = replace(profile, mc={name: args.samples for name in profile.mc})
    with output.locked(out_dir, "verify"), _ClaimsBar(len(chosen)) as bar:
        if deep:
            from .deep import DeepEngine, load_average

            load0 = load_average()
            with DeepEngine(str(out_dir), resume=args.resume, n_jobs=args.jobs, scheduler=args.scheduler,
                            root_seed=profile.root_seed) as engine:
                rows, info = run_claims(args.only, profile, out_dir=str(out_dir), controller=args.controller,
                                        progress=bar.start, done=bar.done, engine=engine)
            info["deep"] = {**engine.info(), "load_average_at_start": load0, "load_average_at_end": load_average()}
        else:
            rows, info = run_claims(args.only, profile, out_dir=str(out_dir), controller=args.controller,
                                    progress=bar.start, done=bar.done)
        doc = document(rows, info)
        doc["partial"] = partial is not None
        doc["selection"] = partial
        write(doc, out_dir)
        for path in output.remove_stale(out_dir, _figure_names(), _written_figures(doc)):
            progress.say(f"verify: removed {path} (a figure this run did not produce)")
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
    print(f"\n{info['simulations']} simulations in {info['seconds']:g} s (profile {info['profile']}); "
          f"wrote {out_dir}/claims.md and claims.json" + (" (a partial report: --only)" if partial else ""))
    return 0


class _ClaimsBar:
    """One bar over the claims with the running verdict counts (on a terminal only; see
    :mod:`maglev.progress`); the simulation batches of each claim have their own bar
    (:mod:`verify.evaluate`)."""

    def __init__(self, total: int):
        from maglev import progress

        self._progress = progress
        self.bar = progress.bar(total, "claims", unit="claim")
        self.counts: dict[str, int] = {}

    def start(self, claim_id: str) -> None:
        self.bar.set_description_str(f"claim {claim_id}")
        self._progress.say(f"verify: {claim_id} ...")

    def done(self, row: dict) -> None:
        self.counts[row["verdict"]] = self.counts.get(row["verdict"], 0) + 1
        self.bar.update(1)
        self.bar.set_postfix_str(", ".join(f"{v} {k}" for k, v in sorted(self.counts.items())))
        self._progress.say(f"verify: {row['id']}: {row['verdict']} ({row['seconds']:g} s)")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bar.set_description_str("claims", refresh=False)
        self.bar.close()
        return False

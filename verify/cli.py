"""``maglev-ftc verify``: run the claim checks and print the verdict table.

``--profile quick`` (the README's main job, <= 3 min on 2 cores) or ``thorough``; ``--only ID``
restricts to some claims; ``--controller LAW`` runs the claims that apply to another law (a
registered name, an entry point, ``package.module:NAME`` or ``file.py:NAME``) and lists the
ones skipped, with why; ``--json`` prints the document; ``--out DIR`` (default results/verify,
results/verify/controller-<law> for another law) receives claims.md, claims.json and one figure
per counterexample.
"""

from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("verify", help="check the paper's claims; print the verdict table")
    p.add_argument("--profile", choices=("quick", "thorough"), default="quick")
    p.add_argument("--only", nargs="+", metavar="ID", default=None, help="claim ids (see --list)")
    p.add_argument("--list", action="store_true", help="list the claim ids (and which laws they apply to) and exit")
    p.add_argument("--controller", metavar="LAW", default="adaptive",
                   help="the law whose claims are checked (default: adaptive, the paper's); claims that do "
                        "not apply to it are skipped and listed")
    p.add_argument("--json", action="store_true", help="print the result document as JSON")
    p.add_argument("--out", metavar="DIR", default=None, help="output directory (default: results/verify)")
    p.set_defaults(func=_cmd_verify)


def _cmd_verify(args) -> int:
    import re
    from pathlib import Path

    from maglev import output
    from maglev.errors import UsageError
    from maglev.registry import get_law

    from .claims import APPLIES_TO, BY_ID, CLAIMS, PROFILES, run_claims
    from .report import document, write

    if args.list:
        for c in CLAIMS:
            print(f"{c.id:26s} {APPLIES_TO[c.id]:10s} {c.source}")
        return 0
    get_law(args.controller)  # an unknown or broken law: exit 2 naming it, before any work
    if args.only:
        unknown = [i for i in args.only if i not in BY_ID]
        if unknown:
            raise UsageError(f"--only: unknown claim id {unknown[0]!r} (allowed: {', '.join(BY_ID)})")
    default = output.repo_root() / "results" / "verify"
    if args.controller != "adaptive":
        default = default / ("controller-" + re.sub(r"[^A-Za-z0-9_.-]+", "_", args.controller).strip("_"))
    # an unusable --out is refused before the minutes of claims, and held while they run
    out_dir = str(output.check_out_dir(default if args.out is None else args.out, "--out"))
    with output.locked(Path(out_dir), "verify"):
        rows, info = run_claims(args.only, PROFILES[args.profile], out_dir=out_dir, controller=args.controller)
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
    print(f"\n{info['simulations']} simulations in {info['seconds']:g} s (profile {info['profile']}); "
          f"wrote {out_dir}/claims.md and claims.json")
    return 0

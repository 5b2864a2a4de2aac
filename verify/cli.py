"""``maglev-ftc verify``: run the claim checks and print the verdict table.

``--profile quick`` (the README's main job, <= 3 min on 2 cores) or ``thorough``; ``--only ID``
restricts to some claims; ``--json`` prints the document; ``--out DIR`` (default
results/verify) receives claims.md, claims.json and one figure per counterexample.
"""

from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("verify", help="check the paper's claims; print the verdict table")
    p.add_argument("--profile", choices=("quick", "thorough"), default="quick")
    p.add_argument("--only", nargs="+", metavar="ID", default=None, help="claim ids (see --list)")
    p.add_argument("--list", action="store_true", help="list the claim ids and exit")
    p.add_argument("--json", action="store_true", help="print the result document as JSON")
    p.add_argument("--out", metavar="DIR", default=None, help="output directory (default: results/verify)")
    p.set_defaults(func=_cmd_verify)


def _cmd_verify(args) -> int:
    from maglev import output
    from maglev.cli import UsageError

    from .claims import BY_ID, CLAIMS, PROFILES, run_claims
    from .report import document, write

    if args.list:
        for c in CLAIMS:
            print(f"{c.id:26s} {c.source}")
        return 0
    if args.only:
        unknown = [i for i in args.only if i not in BY_ID]
        if unknown:
            raise UsageError(f"--only: unknown claim id {unknown[0]!r} (allowed: {', '.join(BY_ID)})")
    out_dir = args.out or str(output.repo_root() / "results" / "verify")
    rows, info = run_claims(args.only, PROFILES[args.profile], out_dir=out_dir)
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
    print(f"\n{info['simulations']} simulations in {info['seconds']:g} s (profile {info['profile']}); "
          f"wrote {out_dir}/claims.md and claims.json")
    return 0

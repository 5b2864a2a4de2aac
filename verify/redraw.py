"""Redraw the counterexample figures of a verify report from its claims.json.

``python3 -m verify.redraw results/verify [results/verify/thorough ...]``

Each counterexample in a report records its scenario in full (``params``): the figure is a
function of it, the kernel's trajectory and the oracle's. This draws it again with the current
figure code, without rerunning the checks (hours for the deep profile), so that the figures of
every committed profile look alike. What it draws is :func:`verify.confirm.compare` of that
scenario (kernel and oracle at the reported scenario's tolerances); the numbers of the report are
untouched. A formula's counterexample (kind ``stl``) and one without a scenario are left as they are.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from maglev.params import Scenario

from .confirm import compare, plot
from .counterexamples import figure_title


def redraw(report_dir: str | Path) -> list[str]:
    """Redraw every counterexample figure of the report in ``report_dir``; the files drawn."""
    d = Path(report_dir)
    doc = json.loads((d / "claims.json").read_text())
    drawn = []
    for claim in doc["claims"]:
        cex = claim.get("counterexample") or {}
        if not cex.get("figure") or not cex.get("params") or cex.get("kind") == "stl":
            continue
        sc = Scenario.from_dict(cex["params"])
        plot(compare(sc), d / cex["figure"], figure_title(claim["id"], cex["kind"], cex.get("note", "")),
             kind=cex["kind"])
        drawn.append(cex["figure"])
    return drawn


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m verify.redraw", description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+", help="verify output directories (each holds a claims.json)")
    args = ap.parse_args(argv)
    for r in args.reports:
        if not (Path(r) / "claims.json").is_file():
            print(f"verify.redraw: error: reports: {r} holds no claims.json", file=sys.stderr)
            return 2
    for r in args.reports:
        for f in redraw(r):
            print(f"{r}/{f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python3 -m verify.bench --docs``: rewrite docs/core.md's bench table from the committed
results/bench/bench.json (:func:`verify.bench.report.rewrite_docs`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .report import rewrite_docs

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python3 -m verify.bench")
    ap.add_argument("--docs", action="store_true", help="rewrite docs/core.md's bench table from results/bench/bench.json")
    ns = ap.parse_args(argv)
    if ns.docs:
        committed = json.loads((ROOT / "results" / "bench" / "bench.json").read_text())
        print("docs/core.md", "rewritten" if rewrite_docs(committed, ROOT / "docs" / "core.md") else "unchanged")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

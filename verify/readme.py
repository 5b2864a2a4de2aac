"""The README's generated blocks: every verdict and every number the README shows, from the
committed results.

``python3 -m verify.readme`` (from the checkout's root) rewrites the blocks between
``<!-- BEGIN NAME -->`` and ``<!-- END NAME -->`` of README.md from

* ``results/verify/claims.json`` (the quick profile): one line per claim, its verdict and one
  sentence of its evidence, and the run's size and wall-clock time;
* ``results/verify/deep/claims.json``: the bounds the deep profile puts on the verdicts that
  hold;
* ``results/bench/bench.json``: the cost of one run.

Nothing else in the README is a number of a result. ``tests/test_docs.py`` fails when a block
differs from what this module generates from the committed JSON, so a regenerated result that
changes a verdict (or a number) fails the tests until this is re-run.

The sentence of evidence is the claim's ``summary`` when the claims document has one, else the
first sentence of its ``evidence`` with long asides (parentheses of more than
:data:`ASIDE_MAX` characters) left out and, past :data:`SENTENCE_MAX` characters, cut at a clause
boundary (``;``) and marked with an ellipsis; claims.md and index.html hold the whole of it.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path
from typing import Any

from maglev import output

__all__ = ["BLOCKS", "blocks", "sentence", "update", "main", "ASIDE_MAX", "SENTENCE_MAX"]

ASIDE_MAX = 24
SENTENCE_MAX = 180
BLOCKS = ("verdicts", "bounds", "cost")


def _strip_asides(text: str) -> str:
    """Drop parenthesised asides longer than ASIDE_MAX characters (innermost first), keep short
    ones such as ``(20)`` or ``(paper 5.5 %)``."""
    prev = None
    while prev != text:
        prev = text
        text = re.sub(r" ?\(([^()]*)\)", lambda m: m.group(0) if len(m.group(1)) <= ASIDE_MAX else "", text)
        if text == prev:  # nested parentheses: an outer group still holding a kept inner one
            text = re.sub(r" ?\((?:[^()]|\([^()]*\))*\)",
                          lambda m: m.group(0) if len(m.group(0)) <= ASIDE_MAX + 2 else "", text)
    return text


def sentence(claim: dict) -> str:
    """One sentence of the claim's evidence (module docstring)."""
    if claim.get("summary"):
        return " ".join(str(claim["summary"]).split())
    text = _strip_asides(" ".join(str(claim["evidence"]).split()))
    sentences = re.split(r"(?<=[.!?])\s+(?=[A-Z])", text)
    first = sentences[0].strip()
    if claim.get("verdict") == "not-reproduced":  # the evidence is the comparison with the paper
        first = next((x.strip() for x in sentences if "(paper" in x), first)
    if len(first) > SENTENCE_MAX:
        clauses = first.split("; ")
        kept = clauses[0]
        for c in clauses[1:]:
            if len(kept) + 2 + len(c) > SENTENCE_MAX:
                break
            kept += "; " + c
        if kept != first:
            first = kept.rstrip(".") + " …"
    return first if first.endswith((".", "…")) else first + "."


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _verdicts(doc: dict) -> str:
    run = doc.get("run") or {}
    lines = ["| claim | verdict | evidence |", "|---|---|---|"]
    for c in doc["claims"]:
        verdict = f"**{c['verdict']}**" if c["verdict"] in ("falsified", "not-reproduced") else c["verdict"]
        lines.append(f"| `{c['id']}` | {verdict} | {_cell(sentence(c))} |")
    lines += ["", f"The committed quick profile (`results/verify/claims.json`, commit "
                  f"`{str((doc.get('provenance') or {}).get('git_commit'))[:10]}`): {run.get('simulations')} "
                  f"simulations in {run.get('seconds'):g} s."]
    return "\n".join(lines)


def _bounds(deep: dict | None) -> str:
    if not deep:
        return "The deep profile has not been run (`results/verify/deep/claims.json` is absent)."
    parts = []
    for c in deep["claims"]:
        if c["verdict"] not in ("holds", "holds-under-premises"):
            continue
        for sp in (c.get("bounds") or {}).get("spaces", []):
            im = sp["implicit"]
            if im.get("upper_bound") is None:
                continue
            parts.append(f"`{c['id']}` {im['failed']} in {im['n']} (≤ {im['upper_bound']:.2g})")
    run = deep.get("run") or {}
    samples = sorted(set((run.get("monte_carlo_samples") or {}).values()))
    per = f"{samples[-1]} " if samples else ""
    return (f"Deep profile (`results/verify/deep/`, {per}Sobol samples a space), each claim that holds: "
            "failures in runs meeting its premises (95 % Clopper–Pearson bound on their share): "
            + "; ".join(parts) + ".")


def _cost(bench: dict | None) -> str:
    if not bench:
        return "No committed bench (`results/bench/bench.json`)."
    rows = {r.get("what"): r for r in bench.get("headline", []) if isinstance(r, dict)}
    picks = []
    for what, r in rows.items():
        unit = f" {r['unit']}" if r.get("unit") else ""
        v = r.get("measured")
        value = (f"{v:,.0f}" if isinstance(v, (int, float)) and v >= 1000 else
                 f"{v:.3g}" if isinstance(v, (int, float)) else str(v))
        if what.startswith("single experiment1_case2: kernel time"):
            picks.append(f"one run of Experiment 1 case 2 (15 s simulated) takes {value}{unit}")
        elif what == "batch, default tolerances, 2 threads":
            picks.append(f"a batch runs {value}{unit} (trajectory-seconds per second) on 2 threads")
    if not picks:
        return "See `results/bench/bench.md` for what a run costs."
    return "The committed bench (`results/bench/bench.md`, compiled kernel): " + "; ".join(picks) + "."


def _read(path: Path) -> dict | None:
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def blocks(root: str | Path) -> dict[str, str]:
    """{block name: its generated markdown} from the committed results under ``root``."""
    root = Path(root)
    doc = _read(root / "results" / "verify" / "claims.json")
    if doc is None:
        raise FileNotFoundError(f"no readable {root / 'results' / 'verify' / 'claims.json'}")
    return {"verdicts": _verdicts(doc), "bounds": _bounds(_read(root / "results" / "verify" / "deep" / "claims.json")),
            "cost": _cost(_read(root / "results" / "bench" / "bench.json"))}


def begin(name: str) -> str:
    return f"<!-- BEGIN {name} (generated: python3 -m verify.readme) -->"


def end(name: str) -> str:
    return f"<!-- END {name} -->"


def current(text: str, name: str) -> str:
    """The text of block ``name`` in ``text`` (stripped); ValueError when it has none."""
    i, j = text.find(begin(name)), text.find(end(name))
    if not 0 <= i < j:
        raise ValueError(f"no {begin(name)} ... {end(name)} block")
    return text[i + len(begin(name)):j].strip()


def update(readme: str | Path, root: str | Path | None = None) -> str:
    """Rewrite every block of ``readme`` from the results under ``root`` (default: the README's
    directory); return the new text. Only the blocks change."""
    readme = Path(readme)
    root = readme.parent if root is None else Path(root)
    text = readme.read_text()
    for name, body in blocks(root).items():
        current(text, name)  # raises naming a missing block
        i, j = text.find(begin(name)), text.find(end(name))
        text = text[:i + len(begin(name))] + "\n" + body + "\n" + text[j:]

    output.atomic_write_text(readme, text)
    return text


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    readme = Path(args[0] if args else "README.md")
    try:
        update(readme)
    except (OSError, ValueError) as err:
        print(f"verify.readme: {err}", file=sys.stderr)
        return 2
    print(f"rewrote the generated blocks of {readme}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

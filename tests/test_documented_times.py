"""Times that cannot drift: the documentation states how long things take only through the
committed bench.

* docs/core.md's speed table is a generated copy of results/bench/bench.json's headline
  (``python3 -m verify.bench --docs``): it must equal what the committed bench generates.
* Nowhere else in README.md, docs/, the testing API's docstrings or any ``--help`` does prose
  state how long a compile, ``verify``, ``reproduce``, a first run or the tests take unless the
  same line cites where the figure comes from (the bench, or a committed result's own record, a
  results/ file): such figures were written by hand and drifted (the docs said a kernel compiled
  in 15-20 s and verify took 35-40 s where 3 minutes were measured). A line that does is named by
  this test.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from verify.bench import report

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "bench" / "bench.json"

#: A hand-written duration of a compile, a first run, verify, reproduce, the LMI report or the tests.
_CLAIM = re.compile(r"(compil\w*|first (use|run|simulate)|verify|reproduce|lmi --report|pytest|quick profile|deep profile|"
                    r"the tests|test suite|\.ci/run)"
                    r"[^.|]{0,100}?"
                    r"\b\d+(?:[.,–-]\d+)?\s?(?:s|min|minutes|seconds)\b", re.I)
#: What a line must name for a duration in it to count as cited: the bench, or a committed
#: result's record (a results/ *file*: an output directory such as "-> ./results/verify/" is not
#: a citation, and let a hand-written "~36 s" through).
_CITES = re.compile(r"bench|results/\S+\.(?:json|md)\b|claims\.json|measured below")
_GENERATED = re.compile(r"<!-- (bench-table|readme:[^>]*|generated[^>]*) -->.*?<!-- /[^>]* -->", re.S)


def _prose(path: Path) -> str:
    return _GENERATED.sub("", path.read_text())


def test_the_docs_speed_table_is_the_committed_benchs():
    doc = json.loads(COMMITTED.read_text())
    text = (ROOT / "docs" / "core.md").read_text()
    assert report.docs_block(doc) in text, "docs/core.md's bench table differs from results/bench/bench.json: " \
        "run `python3 -m verify.bench --docs`"


def _offenders(name: str, text: str) -> list[str]:
    return [f"{name}:{n}: {line.strip()[:120]}" for n, line in enumerate(text.splitlines(), 1)
            if _CLAIM.search(line) and not _CITES.search(line)]


def test_no_hand_written_durations_of_compiles_verify_or_the_tests():
    offenders = []
    # the docs, and the testing API's docstrings (what a downstream team reads with help())
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
                 *sorted((ROOT / "verify" / "testing").glob("*.py")), ROOT / "verify" / "profiles.py"]:
        offenders += _offenders(str(path.relative_to(ROOT)), _prose(path))
    assert not offenders, "durations written by hand (state them through the bench):\n" + "\n".join(offenders)


def test_no_hand_written_durations_in_the_help():
    """Every subcommand's --help, as a user sees it."""
    import argparse

    from maglev.cli import build_parser

    parser = build_parser()
    offenders = _offenders("maglev-ftc --help", parser.format_help())
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                # argparse wraps at the terminal's width: join the lines a phrase may span, then
                # one line per option, each read as said of the subcommand ("reproduce --quick ...")
                text = " ".join(sub.format_help().split())
                options = re.split(r"\s(?=--?[a-z])", text)
                offenders += _offenders(f"maglev-ftc {name} --help", "\n".join(f"{name} {o}" for o in options))
    assert not offenders, "durations written by hand in --help:\n" + "\n".join(offenders)


def test_the_claim_pattern_finds_what_drifted():
    """The pattern is not vacuous: the figures that drifted are found."""
    for drifted in ("The first run of a law compiles a kernel for it (~15–20 s; cached",
                    "the quick profile takes about 35–40 s on two cores",
                    "The tests take ~1-2 min once the kernels are compiled",
                    "maglev-ftc verify                      # quick profile, ~36 s on 2 cores: verdict table -> ./results/verify/",
                    "The first simulation of each (plant, law) compiles its kernel (15-20 s) or loads it",
                    "reproduce --quick coarse calibration grid, <= 2 min on 2 cores; a partial run",
                    "maglev-ftc reproduce                      # everything (~70 s on 2 cores) -> ./results/paper/"):
        assert _offenders("drifted", drifted), drifted

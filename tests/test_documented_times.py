"""Times that cannot drift: the documentation states how long things take only through the
committed bench.

* docs/core.md's speed table is a generated copy of results/bench/bench.json's headline
  (``python3 -m verify.bench --docs``): it must equal what the committed bench generates.
* Nowhere else in README.md or docs/ does prose state how long a compile, ``verify``, a first
  run or the tests take unless the same line cites where the figure comes from (the bench, or a
  committed result's own record under results/): such figures were written by hand and drifted
  (the docs said a kernel compiled in 15-20 s and verify took 35-40 s where 3 minutes were
  measured). A line that does is named by this test.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from verify.bench import report

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "results" / "bench" / "bench.json"

#: A hand-written duration of a compile, a first run, verify or the test suite.
_CLAIM = re.compile(r"(compil\w*|first (use|run|simulate)|verify|quick profile|deep profile|the tests|test suite|\.ci/run)"
                    r"[^.|]{0,60}?"
                    r"\b\d+(?:[.,–-]\d+)?\s?(?:s|min|minutes|seconds)\b", re.I)
_GENERATED = re.compile(r"<!-- (bench-table|readme:[^>]*|generated[^>]*) -->.*?<!-- /[^>]* -->", re.S)


def _prose(path: Path) -> str:
    return _GENERATED.sub("", path.read_text())


def test_the_docs_speed_table_is_the_committed_benchs():
    doc = json.loads(COMMITTED.read_text())
    text = (ROOT / "docs" / "core.md").read_text()
    assert report.docs_block(doc) in text, "docs/core.md's bench table differs from results/bench/bench.json: " \
        "run `python3 -m verify.bench --docs`"


def test_no_hand_written_durations_of_compiles_verify_or_the_tests():
    offenders = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for n, line in enumerate(_prose(path).splitlines(), 1):
            if _CLAIM.search(line) and not ("bench" in line or "results/" in line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:120]}")
    assert not offenders, "durations written by hand (state them through the bench):\n" + "\n".join(offenders)


def test_the_claim_pattern_finds_what_drifted():
    """The pattern is not vacuous: the figures that drifted are found."""
    for drifted in ("The first run of a law compiles a kernel for it (~15–20 s; cached",
                    "the quick profile takes about 35–40 s on two cores",
                    "The tests take ~1-2 min once the kernels are compiled"):
        assert _CLAIM.search(drifted), drifted

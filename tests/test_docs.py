"""The examples of README.md and docs/*.md run as they are written.

Every fenced block names its language. Shell blocks (``sh``, ``bash``, ``console``) run line by
line with bash, with this environment's ``maglev-ftc`` first on PATH, in a fresh temporary
directory, so whatever they write lands there and not in the checkout; every line must exit 0.
TOML blocks are study specs: they must load and validate with :func:`studies.spec.load_spec`.
``text`` blocks are output or illustration and are not run; ``python`` blocks of docs/testing.md
are run by tests/testing/test_docs.py.

An HTML comment on the line(s) just above a fence says how the block is run:

* ``<!-- slow -->``: a long example, run with ``-m slow`` only;
* ``<!-- skip: REASON -->``: not run, for the reason given (shown by ``pytest -rs``);
* ``<!-- file: NAME -->``: the block is also saved as NAME in the temporary directory of every
  shell block of the same page, so the page's commands can use it.

Two lines of the README's "two commands" are not run as written: ``python3 -m pip install ...
&&`` is the installation the test run already is (the rest of the line runs), and the test
command itself is not run from inside the tests (tests/test_constraints.py checks that it is
.ci/run's command).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL = {"sh", "bash", "console"}
LANGUAGES = SHELL | {"toml", "python", "text"}
MARKER = re.compile(r"<!--\s*(slow|skip|file)\s*(?::\s*(.*?))?\s*-->")
INSTALL = re.compile(r"^python3 -m pip install [^&]*&&\s*")
TEST_COMMAND = "python3 -m pytest"
#: Per line: a command that takes longer is a failure, not a hang.
TIMEOUT_S = {"fast": 300, "slow": 3600}


@dataclass(frozen=True)
class Block:
    page: Path
    line: int              # 1-based line of the opening fence
    lang: str
    text: str
    slow: bool = False
    skip: str | None = None
    file: str | None = None

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT).as_posix()}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of ``page`` with the markers of the comment lines just above each."""
    out, lines = [], page.read_text().splitlines()
    i = 0
    while i < len(lines):
        if not lines[i].startswith("```"):
            i += 1
            continue
        lang, start = lines[i][3:].strip(), i
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        assert j < len(lines), f"{page.name}:{start + 1}: unclosed fence"
        marks: dict[str, str] = {}
        k = start - 1
        while k >= 0 and (m := MARKER.fullmatch(lines[k].strip())):
            marks[m.group(1)] = m.group(2) or ""
            k -= 1
        if "skip" in marks:
            assert marks["skip"], f"{page.name}:{start + 1}: a skipped block needs a reason (<!-- skip: why -->)"
        out.append(Block(page, start + 1, lang, "\n".join(lines[start + 1:j]) + "\n",
                         slow="slow" in marks, skip=marks.get("skip"), file=marks.get("file")))
        i = j + 1
    return out


ALL = [b for p in PAGES for b in blocks(p)]


def _param(b: Block):
    marks = [pytest.mark.slow] if b.slow else []
    if b.skip:
        marks.append(pytest.mark.skip(reason=f"{b.id}: {b.skip}"))
    return pytest.param(b, id=b.id, marks=marks)


def commands(b: Block) -> list[str]:
    """The command lines of a shell block (``console``: the lines after ``$ ``)."""
    if b.lang == "console":
        return [ln[2:].strip() for ln in b.text.splitlines() if ln.startswith("$ ")]
    return [ln.strip() for ln in b.text.splitlines() if ln.strip() and not ln.strip().startswith("#")]


def ci_test_command() -> str:
    return next(ln for ln in (ROOT / ".ci" / "run").read_text().splitlines() if ln.startswith("python3 "))


def test_every_fence_names_a_known_language():
    bad = [f"{b.id}: {b.lang or '(none)'}" for b in ALL if b.lang not in LANGUAGES]
    assert not bad, f"fences must be one of {sorted(LANGUAGES)} (text: not run): {bad}"


def test_there_are_examples_to_run():
    """The parametrised tests below would pass vacuously on a page whose fences lost their tags."""
    assert sum(b.lang in SHELL and not b.slow and not b.skip for b in ALL) >= 6
    assert sum(b.lang == "toml" for b in ALL) >= 2


@pytest.mark.parametrize("block", [_param(b) for b in ALL if b.lang == "toml"])
def test_toml_example_is_a_valid_study_spec(block, tmp_path):
    from studies.spec import load_spec

    path = tmp_path / (block.file or "example.toml")
    path.write_text(block.text)
    spec = load_spec(path)  # raises SpecError (one line naming the key) on a bad spec
    assert spec.n_samples() > 0


@pytest.mark.parametrize("block", [_param(b) for b in ALL if b.lang in SHELL])
def test_shell_example_runs(block, tmp_path):
    for other in blocks(block.page):
        if other.file:
            (tmp_path / other.file).write_text(other.text)
    bin_dir = Path(sys.executable).parent
    assert (bin_dir / "maglev-ftc").exists(), f"no maglev-ftc next to {sys.executable}"
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", "CI": "1",
           "MPLBACKEND": "Agg"}
    env = {k: v for k, v in env.items() if not k.startswith("PYTEST_")}
    ran = 0
    for line in commands(block):
        line = INSTALL.sub("", line)  # the installation this test run already is
        if line.startswith(TEST_COMMAND):
            assert line.split("#", 1)[0].strip() in ci_test_command(), (line, ci_test_command())
            continue  # the test suite itself: not from inside it
        res = subprocess.run(["bash", "-c", line], cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=TIMEOUT_S["slow" if block.slow else "fast"])
        assert res.returncode == 0, (f"{block.id}: `{line}` exited {res.returncode}\n"
                                     f"stdout: {res.stdout[-2000:]}\nstderr: {res.stderr[-2000:]}")
        ran += 1
    assert ran, f"{block.id}: a shell block with no command to run"


def test_links_point_at_files_in_the_repository():
    """Relative links and images resolve (no page cites a file that is not there, e.g. the
    design notes that live outside the repository)."""
    missing = []
    for page in PAGES:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            if not (page.parent / path).exists():
                missing.append(f"{page.name}: {target}")
        if "DESIGN.md" in text:
            missing.append(f"{page.name}: DESIGN.md (not in the repository)")
    assert not missing, missing


def test_the_studies_overview_is_the_committed_summaries():
    """docs/studies.md's generated block is what studies.report.update_overview() writes from
    the committed summaries (re-run it after the built-in studies were regenerated)."""
    from studies import report

    text = (ROOT / "docs" / "studies.md").read_text()
    i, j = text.find(report.OVERVIEW_BEGIN), text.find(report.OVERVIEW_END)
    assert 0 <= i < j
    assert text[i + len(report.OVERVIEW_BEGIN):j].strip() == report.overview_markdown().strip(), (
        "docs/studies.md's overview is stale: python3 -c 'import studies.report as r; r.update_overview()'")


def test_update_overview_touches_only_its_block(tmp_path):
    from studies import report

    page = tmp_path / "studies.md"
    page.write_text(f"# Studies\n\nhand-written\n\n{report.OVERVIEW_BEGIN}\nold\n{report.OVERVIEW_END}\n\nmore\n")
    report.update_overview(page, results_dir=tmp_path / "none")
    text = page.read_text()
    assert text.startswith("# Studies\n\nhand-written\n\n") and text.endswith(f"{report.OVERVIEW_END}\n\nmore\n")
    assert "old" not in text and "**liftoff**: not run yet." in text
    no_block = tmp_path / "other.md"
    no_block.write_text("no blocks here\n")
    with pytest.raises(ValueError, match="no <!-- BEGIN studies-overview -->"):
        report.update_overview(no_block)


def test_the_readme_verdicts_are_the_committed_ones():
    """Every generated block of the README (verdicts, bounds, cost) is what verify.readme writes
    from the committed results: a regenerated claims.json, deep run or bench that changes a
    verdict or a number fails here until ``python3 -m verify.readme`` is re-run."""
    from verify import readme

    text = (ROOT / "README.md").read_text()
    for name, body in readme.blocks(ROOT).items():
        assert readme.current(text, name) == body.strip(), (
            f"README.md's {name} block is stale: python3 -m verify.readme")


def test_the_readme_names_every_committed_claim_once_with_its_verdict():
    import json

    from verify import readme

    doc = json.loads((ROOT / "results" / "verify" / "claims.json").read_text())
    block = readme.current((ROOT / "README.md").read_text(), "verdicts")
    shown = {}
    for row in block.splitlines():
        m = re.match(r"\| `([a-z0-9-]+)` \| \**([a-z-]+)", row)
        if m:
            assert m.group(1) not in shown, f"{m.group(1)} twice in the README's verdicts"
            shown[m.group(1)] = m.group(2)
    assert shown == {c["id"]: c["verdict"] for c in doc["claims"]}


def test_the_readme_is_a_short_page_with_a_glossary():
    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) < 8000, f"README.md is {len(text.encode())} bytes: history goes to CHANGELOG.md"
    glossary = text[text.index("## Glossary"):]
    for term in ("varpi", "zeta_hat", "K_s", "Premises", "Oracle", "Sobol", "Clopper", "STL", "Bounded proxy",
                 "holds-under-premises", "falsified", "not-reproduced"):
        assert term in glossary, term


def test_the_readme_generator_follows_the_results(tmp_path):
    """A changed verdict or number in claims.json changes the generated block (so the test above
    fails on a stale README), and the generator rewrites only its blocks."""
    import json
    import shutil

    from verify import readme

    (tmp_path / "results" / "verify").mkdir(parents=True)
    doc = json.loads((ROOT / "results" / "verify" / "claims.json").read_text())
    before = readme._verdicts(doc)
    doc["claims"][0]["verdict"] = "holds"
    doc["claims"][0]["evidence"] = "Every one of 12345 runs converged. More words."
    (tmp_path / "results" / "verify" / "claims.json").write_text(json.dumps(doc))
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    text = readme.update(tmp_path / "README.md")
    after = readme.current(text, "verdicts")
    assert after != before.strip()
    assert f"| `{doc['claims'][0]['id']}` | holds | Every one of 12345 runs converged. |" in after
    original = (ROOT / "README.md").read_text()
    outside = lambda t: re.sub(r"<!-- BEGIN (\w+).*?<!-- END \1 -->", "", t, flags=re.S)  # noqa: E731
    assert outside(text) == outside(original)


def test_the_readme_sentence_keeps_short_asides_and_cuts_at_a_clause():
    from verify.readme import sentence

    c = {"evidence": "Peak 1.59 % (paper 5.5 %) here (a very long aside that the README has no room for); b; c. Next."}
    assert sentence(c) == "Peak 1.59 % (paper 5.5 %) here; b; c."
    assert sentence({"summary": "  One   line. ", "evidence": "x"}) == "One line."
    long = {"evidence": "; ".join(["clause number %d of a long sentence" % k for k in range(12)]) + "."}
    out = sentence(long)
    assert out.endswith(" …") and len(out) < 200 and out.startswith("clause number 0")

"""issue 25, item 5: while ``verify``, ``study`` or ``reproduce`` runs into a pipe or a file, a
progress line on stderr at most every 10 s (done / total, elapsed, remaining); ``-v`` adds one
line per stage; ``-q`` silences both. The commands run in-process (maglev.cli.main) with stderr
captured (a pipe, as far as they can tell) and a fake clock that moves 11 s at each reading, so
that every progress update is due a line; nothing is timed."""

from __future__ import annotations

import re
import textwrap

import pytest

from maglev import progress
from maglev.cli import main

SPEC = """
question = "progress"
[base]
"solver.t_end" = 1.0
"reference.t_command" = 0.2
[sampler]
kind = "random"
samples = 6
seed = 5
[dimensions."fault_left.degree"]
low = 0.2
high = 1.0
[output]
metrics = ["tail_error_m_1"]
"""

PROGRESS_LINE = re.compile(r"^study progress: (\d+)/6 sim \(\d+ %\), \d+:\d\d elapsed(, about \d+:\d\d remaining)?( \(done\))?$")


class Ticking:
    """A clock that moves 11 s each time it is read."""

    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        self.t += 11.0
        return self.t


@pytest.fixture
def ticking(monkeypatch):
    monkeypatch.setattr(progress, "_clock", Ticking())
    monkeypatch.setitem(progress._LAST_LINE, "t", None)
    monkeypatch.delenv("CI", raising=False)
    yield
    progress.configure()


class _Still:
    """A clock that moves only when the test moves it."""

    def __init__(self):
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def pipe_clock(monkeypatch):
    clock = _Still()
    monkeypatch.setattr(progress, "_clock", clock)
    monkeypatch.setitem(progress._LAST_LINE, "t", None)
    monkeypatch.delenv("CI", raising=False)
    progress.configure()
    yield clock
    progress.configure()


@pytest.fixture
def spec_file(tmp_path):
    p = tmp_path / "progress.toml"
    p.write_text(textwrap.dedent(SPEC))
    return p


def _study(spec_file, tmp_path, *flags):
    return main(["study", str(spec_file), "--out", str(tmp_path / "out"), "--n-jobs", "1", "--chunk-size", "2", *flags])


def test_study_into_a_pipe_prints_progress_lines(spec_file, tmp_path, capsys, ticking):
    assert _study(spec_file, tmp_path) == 0
    err = capsys.readouterr().err.splitlines()
    lines = [ln for ln in err if ln.startswith("study progress:")]
    assert lines, err
    assert all(PROGRESS_LINE.match(ln) for ln in lines), lines
    done = [int(PROGRESS_LINE.match(ln).group(1)) for ln in lines]
    assert done == sorted(done) and done[-1] == 6 and lines[-1].endswith("(done)")
    assert not any("designed" in ln for ln in err)   # stage lines only with -v


def test_study_v_says_each_stage(spec_file, tmp_path, capsys, ticking):
    assert _study(spec_file, tmp_path, "-v") == 0
    err = capsys.readouterr().err
    for stage in ("designed 6 samples", "0 samples from checkpoints, 6 to simulate in 3 chunks",
                  "wrote " + str(tmp_path / "out" / "samples.csv"), "wrote summary.json, README.md"):
        assert f"study progress: {stage}" in err, (stage, err)


def test_study_q_is_silent(spec_file, tmp_path, capsys, ticking):
    assert _study(spec_file, tmp_path, "-q") == 0
    assert capsys.readouterr().err == ""


def test_reproduce_says_its_stages_and_its_progress(tmp_path, capsys, ticking, monkeypatch):
    """The three stages of reproduce (runs, figures, calibration) are its progress: the work is
    replaced by its log calls, the command's own wiring runs."""
    import verify.reproduce as R

    def fake(out, log=print, **kw):
        for stage in ("simulated 24 runs", "drew 14 figures", "calibration (full grid)"):
            log(stage)
        return {"rows": [], "figures": []}

    monkeypatch.setattr(R, "reproduce", fake)
    monkeypatch.setattr(R, "render_table_md", lambda rows: "")
    assert main(["reproduce", "--out", str(tmp_path / "paper"), "-v"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "reproduce: simulated 24 runs" in err and "reproduce: calibration (full grid)" in err
    assert any(re.match(r"^reproduce: [123]/3 stage \(\d+ %\), \d+:\d\d elapsed", ln) for ln in err), err
    assert main(["reproduce", "--out", str(tmp_path / "paper2"), "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_verify_claims_progress_into_a_pipe(capsys, ticking):
    """verify's claims bar: a line as claims finish, with the running verdict counts."""
    from verify.cli import _ClaimsBar

    progress.configure()
    with _ClaimsBar(["exp1-fault", "global-stability", "exp2-fault"]) as bar:
        for cid, verdict in (("exp1-fault", "holds"), ("global-stability", "fails"), ("exp2-fault", "holds")):
            bar.start(cid)
            bar.done({"id": cid, "verdict": verdict, "seconds": 1.0})
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("claim exp1-fault: 1/3 claim (33 %), 1 holds, ")
    assert "about" in err[0] and "remaining" in err[0]
    assert err[-1].startswith("claims: 3/3 claim (100 %), 1 fails, 2 holds, ") and err[-1].endswith("(done)")


def test_verify_estimates_the_time_left_from_the_last_reports_claim_times(pipe_clock, capsys):
    """The claims differ in cost by 10^3: the time left is the last report's, at this run's
    pace, not the count's. Last time a took 10 s and b 30 s: a done in 11 s leaves ~33 s."""
    from verify.cli import _ClaimsBar

    clock = pipe_clock
    with _ClaimsBar(["a", "b"], ({"a": 10.0, "b": 30.0}, 30.0)) as bar:
        bar.start("a")
        clock.t += 11.0
        bar.done({"id": "a", "verdict": "holds", "seconds": 11.0})
        assert capsys.readouterr().err.splitlines()[0].endswith("0:11 elapsed, about 0:33 remaining")
        assert bar._left(5.0) == 15.0
    fresh = _ClaimsBar(["a", "b"], ({"a": 10.0, "b": 30.0}, 30.0))
    assert fresh._left(12.0) == 18.0 and fresh._left(31.0) is None   # nothing done: the last wall time left
    fresh.bar.close()


def test_the_last_report_is_read_as_data_and_anything_odd_is_no_estimate(tmp_path):
    import json

    from verify.cli import _last_times

    def report(**run):
        doc = {"run": {"profile": "quick", "seconds": 60.0, **run},
               "claims": [{"id": "a", "seconds": 10.0}, {"id": "b", "seconds": 30.0}]}
        (tmp_path / "claims.json").write_text(json.dumps(doc))

    assert _last_times(tmp_path, "quick", ["a", "b"]) is None   # no report
    report()
    assert _last_times(tmp_path, "quick", ["a", "b"]) == ({"a": 10.0, "b": 30.0}, 60.0)
    assert _last_times(tmp_path, "quick", ["a"]) == ({"a": 10.0}, 60.0)
    assert _last_times(tmp_path, "thorough", ["a", "b"]) is None   # another profile's
    assert _last_times(tmp_path, "quick", ["a", "c"]) is None      # a claim it did not time
    report(seconds="NaN")
    assert _last_times(tmp_path, "quick", ["a", "b"]) is None
    for text in ("[", "[" * 100_000 + "]" * 100_000, '{"run": 1}', "null", '{"run": {"profile": "quick"}}'):
        (tmp_path / "claims.json").write_text(text)
        assert _last_times(tmp_path, "quick", ["a", "b"]) is None, text[:20]
    _fifo_is_no_estimate(tmp_path / "claims.json", lambda: _last_times(tmp_path, "quick", ["a"]))


def _fifo_is_no_estimate(path, read):
    """A FIFO where the earlier report was is not read (reading one blocks until someone writes
    to it: the command would hang before it starts): no estimate, at once."""
    import os
    import threading

    path.unlink()
    os.mkfifo(path)
    got = []
    reader = threading.Thread(target=lambda: got.append(read()), daemon=True)
    reader.start()
    reader.join(timeout=10)
    if reader.is_alive():  # unblock the reader so that the test ends, then fail
        with open(path, "w"):
            pass
        pytest.fail("the estimate's reader blocked on a FIFO")
    assert got == [None]


def test_claims_run_beside_the_parent_count_for_nothing_in_the_estimate(pipe_clock):
    """A second worker runs verify.claims.AHEAD while the parent runs the rest: their times are
    not the wall time's. b ran beside: a done in 10 s of the parent's 10 + 20 leaves 20 s."""
    from verify.cli import _ClaimsBar

    bar = _ClaimsBar(["a", "b", "c"], ({"a": 10.0, "b": 40.0, "c": 20.0}, 30.0), beside=("b",))
    bar.done({"id": "a", "verdict": "holds", "seconds": 10.0})
    assert bar._left(10.0) == 20.0
    bar.bar.close()
    only_beside = _ClaimsBar(["b"], ({"b": 40.0}, 40.0), beside=("b",))
    assert only_beside._last is None   # nothing left to weigh: the count's estimate
    only_beside.bar.close()


def test_bench_estimates_the_time_left_from_the_last_benchs_section_times(pipe_clock):
    """The bench's sections differ in cost by more than 100x. Last time a took 10 s, b 30 s and
    c 60 s: this run took 20 s for a (twice the pace), so b's start leaves 180 s, 30 s into b
    150 s, and b over its time counts as ending now (c's 120 s)."""
    from verify.bench.cli import _SectionClock

    clock = pipe_clock
    left = _SectionClock(["a", "b", "c"], {"a": 10.0, "b": 30.0, "c": 60.0})
    assert left(0.0) == 100.0          # nothing started: the last run's whole time
    left.start()
    clock.t += 5.0
    assert left(5.0) == 95.0           # 5 s into a, at the last run's pace
    clock.t += 15.0
    left.start()
    assert left(20.0) == 180.0
    assert left(50.0) == 150.0
    assert left(200.0) == 120.0
    left.start()
    left.start()
    assert left(300.0) is None         # past the last section


def test_the_bench_line_names_the_section_starting_and_its_estimate(pipe_clock, capsys, tmp_path, monkeypatch):
    """Into a pipe, the line printed as a section starts names it, with the time left from the
    replaced bench.json: external-law took 10 s last time and 20 s now, so lmi's 30 s last time
    are about 1:00 now."""
    import json

    from verify.bench import sections

    clock = pipe_clock
    (tmp_path / "bench.json").write_text(json.dumps(
        {"quick": False, "partial": True, "sections": {"external-law": {"wall_s": 10.0}, "lmi": {"wall_s": 30.0}}}))

    def slow(quick):
        clock.t += 20.0
        return {}

    monkeypatch.setitem(sections._RUNNERS, "external-law", slow)
    monkeypatch.setitem(sections._RUNNERS, "lmi", lambda quick: {"design_and_certify_s": 0.25})
    assert main(["bench", "--only", "external-law", "lmi", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    assert "bench: lmi: 1/2 section (50 %), 0:20 elapsed, about 1:00 remaining" in err, err


def test_the_last_bench_is_read_as_data_and_anything_odd_is_no_estimate(tmp_path):
    import json

    from verify.bench.cli import _last_sections

    def bench(quick=False, **lmi):
        doc = {"quick": quick, "sections": {"single": {"wall_s": 10.0}, "lmi": {"wall_s": 3.0, **lmi}}}
        (tmp_path / "bench.json").write_text(json.dumps(doc))

    assert _last_sections(tmp_path, ["single", "lmi"], False) is None   # no bench.json
    bench()
    assert _last_sections(tmp_path, ["single", "lmi"], False) == {"single": 10.0, "lmi": 3.0}
    assert _last_sections(tmp_path, ["lmi"], False) == {"lmi": 3.0}
    assert _last_sections(tmp_path, ["single", "lmi"], True) is None    # a --quick run's times
    assert _last_sections(tmp_path, ["single", "stl"], False) is None   # a section it did not time
    for bad in ("NaN", -1.0, "3"):
        bench(wall_s=bad)
        assert _last_sections(tmp_path, ["lmi"], False) is None, bad
    bench(quick=1)   # not a boolean
    assert _last_sections(tmp_path, ["lmi"], False) is None
    for text in ("[", "[" * 100_000 + "]" * 100_000, '{"quick": false}', "null", '{"quick": false, "sections": []}'):
        (tmp_path / "bench.json").write_text(text)
        assert _last_sections(tmp_path, ["lmi"], False) is None, text[:20]
    _fifo_is_no_estimate(tmp_path / "bench.json", lambda: _last_sections(tmp_path, ["lmi"], False))

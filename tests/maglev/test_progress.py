"""What progress is shown (maglev.progress): a bar to a person at a terminal, a line at most every
10 s into a pipe or a file, nothing with -q. Tested by faking the terminal and the clock, not by
timing anything."""

from __future__ import annotations

import io

import pytest

from maglev import progress


class _Stream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


@pytest.fixture
def terminal(monkeypatch):
    """stderr is a terminal, CI unset, default verbosity; restored afterwards."""
    stream = _Stream(True)
    monkeypatch.setattr(progress, "_stderr", lambda: stream)
    monkeypatch.delenv("CI", raising=False)
    progress.configure()
    yield stream
    progress.configure()


def test_a_bar_on_a_terminal(terminal):
    assert progress.enabled()
    bar = progress.bar(3, "claims", unit="claim")
    assert not isinstance(bar, progress.NullBar)
    bar.update(3)
    bar.close()
    text = terminal.getvalue()
    assert "claims" in text and "3/3" in text and "claim/s" in text  # count, rate


def test_lines_not_a_bar_into_a_pipe(terminal, monkeypatch):
    monkeypatch.setattr(progress, "_stderr", lambda: _Stream(False))
    assert not progress.enabled() and progress.lines_enabled()
    assert isinstance(progress.bar(3, "x"), progress.LineBar)


def test_quiet_in_ci(terminal, monkeypatch):
    monkeypatch.setenv("CI", "true")
    assert not progress.enabled()


def test_nothing_with_q(terminal):
    progress.configure(quiet=True)
    assert not progress.enabled() and not progress.lines_enabled()
    assert isinstance(progress.bar(3, "x"), progress.NullBar)


def test_lines_with_json(terminal):
    """--json: stdout is the document, so no bar; the lines go to stderr."""
    progress.configure(bars=False)
    assert not progress.enabled()
    assert isinstance(progress.bar(3, "x"), progress.LineBar)


def test_stream_without_isatty(terminal, monkeypatch):
    monkeypatch.setattr(progress, "_stderr", lambda: object())
    assert not progress.enabled()


def test_verbose_lines_only_with_v(terminal):
    progress.say("hidden")
    progress.configure(verbose=True)
    progress.say("shown")
    progress.configure(verbose=True, quiet=True)
    progress.say("hidden too")
    assert terminal.getvalue() == "shown\n"


def test_null_bar_counts():
    b = progress.NullBar()
    with b:
        b.update(2)
        b.set_postfix_str("1 holds")
    assert b.n == 2


def test_cli_q_and_v_before_or_after_the_command(terminal, capsys):
    from maglev.cli import build_parser, configure_verbosity, main

    for argv in (["-q", "verify", "--list"], ["verify", "--list", "-q"]):
        configure_verbosity(build_parser().parse_args(argv))
        assert not progress.enabled(), argv
    configure_verbosity(build_parser().parse_args(["verify", "--list", "-v"]))
    assert progress.verbose() and progress.enabled()
    configure_verbosity(build_parser().parse_args(["verify", "--list", "--json"]))
    assert not progress.enabled()
    assert main(["verify", "--list", "-q", "-v"]) == 2
    assert "-q/--quiet conflicts with -v/--verbose" in capsys.readouterr().err


def test_study_runner_follows_the_same_rule(terminal, monkeypatch):
    from studies.runner import progress_enabled

    assert progress_enabled(True) and not progress_enabled(False)
    progress.configure(quiet=True)
    assert not progress_enabled(True)


class FakeClock:
    def __init__(self, t: float = 1000.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def pipe(monkeypatch):
    """stderr is a pipe, the clock is fake and no line has been printed yet in this process."""
    stream, clock = _Stream(False), FakeClock()
    monkeypatch.setattr(progress, "_stderr", lambda: stream)
    monkeypatch.setattr(progress, "_clock", clock)
    monkeypatch.setitem(progress._LAST_LINE, "t", None)
    monkeypatch.delenv("CI", raising=False)
    progress.configure()
    yield stream, clock
    progress.configure()


def test_a_line_at_most_every_ten_seconds_with_done_total_elapsed_and_remaining(pipe):
    stream, clock = pipe
    bar = progress.bar(100, "study liftoff", unit="sim")
    for t, n in ((5.0, 10), (9.9, 10), (10.0, 10), (15.0, 10), (19.9, 10), (20.0, 10)):
        clock.t = 1000.0 + t
        bar.update(n)
    assert stream.getvalue().splitlines() == [
        "study liftoff: 30/100 sim (30 %), 0:10 elapsed, about 0:23 remaining",
        "study liftoff: 60/100 sim (60 %), 0:20 elapsed, about 0:13 remaining",
    ]
    clock.t = 1024.0
    bar.update(40)   # 4 s after the last line: none
    bar.close()      # but the closing line of a bar that spoke
    assert stream.getvalue().splitlines()[-1] == "study liftoff: 100/100 sim (100 %), 0:24 elapsed (done)"


def test_a_short_run_prints_nothing(pipe):
    stream, clock = pipe
    with progress.bar(5, "reproduce", unit="stage") as bar:
        clock.t += 9.0
        bar.update(5)
    assert stream.getvalue() == ""


def test_the_estimate_counts_only_this_runs_work(pipe):
    """Samples from checkpoints came for free: the rate is of the ones simulated now."""
    stream, clock = pipe
    bar = progress.bar(1000, "study x", unit="sim", initial=900)
    clock.t += 10.0
    bar.update(50)   # 50 in 10 s: 50 left take 10 s more
    assert stream.getvalue() == "study x: 950/1000 sim (95 %), 0:10 elapsed, about 0:10 remaining\n"


def test_the_interval_is_the_processs_not_each_bars(pipe):
    """An outer bar (the claims) and an inner one (a claim's simulations) share one budget, and
    the inner one closes without a line of its own."""
    stream, clock = pipe
    outer = progress.bar(4, "claims", unit="claim")
    inner = progress.bar(10, "simulate", unit="sim", leave=False)
    clock.t += 10.0
    inner.update(5)
    outer.update(1)
    clock.t += 10.0
    outer.update(1)
    inner.update(5)
    inner.close()
    lines = stream.getvalue().splitlines()
    assert lines == ["simulate: 5/10 sim (50 %), 0:10 elapsed, about 0:10 remaining",
                     "claims: 2/4 claim (50 %), 0:20 elapsed, about 0:20 remaining"]


def test_q_silences_the_lines(pipe):
    stream, clock = pipe
    progress.configure(quiet=True)
    bar = progress.bar(10, "x")
    clock.t += 60.0
    bar.update(5)
    bar.close()
    progress.say("a stage")
    assert stream.getvalue() == ""


def test_a_bar_without_total_says_the_count():
    b = progress.LineBar(None, "bench", unit="section")
    b.update(3)
    assert b.line(b._t0 + 12.0) == "bench: 3 section, 0:12 elapsed"


def _wait_for(cond, timeout: float = 5.0) -> bool:
    """Real time: the heartbeat is a thread (its poll made short by the test)."""
    import time

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.005)
    return cond()


def test_a_heartbeat_bar_speaks_when_its_count_stands_still_and_stops_when_closed(pipe, monkeypatch):
    """A claim's search or a classification updates no bar for minutes: the outer bar's
    heartbeat says it is still working, once an interval has passed since the process's last
    line, and never again once closed."""
    stream, clock = pipe
    monkeypatch.setattr(progress, "HEARTBEAT_POLL_S", 0.01)
    bar = progress.bar(4, "claim theorem1-convergence", unit="claim", heartbeat=True)
    clock.t += 9.0
    assert not _wait_for(lambda: stream.getvalue(), timeout=0.2)   # not yet due
    clock.t += 1.0
    assert _wait_for(lambda: stream.getvalue())
    assert stream.getvalue() == "claim theorem1-convergence: 0/4 claim (0 %), 0:10 elapsed\n"
    clock.t += 10.0
    assert _wait_for(lambda: stream.getvalue().count("\n") == 2)   # and again an interval later
    bar.close()
    after = stream.getvalue()
    clock.t += 60.0
    assert not _wait_for(lambda: stream.getvalue() != after, timeout=0.2)


def test_a_bar_without_heartbeat_waits_for_its_updates(pipe, monkeypatch):
    stream, clock = pipe
    monkeypatch.setattr(progress, "HEARTBEAT_POLL_S", 0.01)
    bar = progress.bar(4, "simulate", unit="sim", leave=False)
    clock.t += 60.0
    assert not _wait_for(lambda: stream.getvalue(), timeout=0.2)
    bar.close()


def test_a_heartbeat_into_a_closed_pipe_stops_quietly(pipe, monkeypatch):
    """The reader of stderr went away: the heartbeat's thread ends, raising nothing."""
    stream, clock = pipe
    monkeypatch.setattr(progress, "HEARTBEAT_POLL_S", 0.01)
    errors = []
    monkeypatch.setattr("threading.excepthook", lambda args: errors.append(args.exc_type))
    stream.close()   # writing raises ValueError, as a closed stream does
    bar = progress.bar(4, "claims", unit="claim", heartbeat=True)
    clock.t += 20.0
    threads = [t for t in __import__("threading").enumerate() if t.name == "maglev-progress-heartbeat"]
    assert threads
    assert _wait_for(lambda: not any(t.is_alive() for t in threads))
    assert errors == []
    bar.close()   # it printed nothing: nothing to close into


def test_an_estimate_of_ones_own_replaces_the_counts(pipe):
    """Units of unequal cost: the caller's estimate of the time left is printed instead."""
    stream, clock = pipe
    bar = progress.bar(3, "claims", unit="claim", estimate=lambda elapsed: 100.0 - elapsed)
    clock.t += 10.0
    bar.update(1)
    assert stream.getvalue() == "claims: 1/3 claim (33 %), 0:10 elapsed, about 1:30 remaining\n"
    b2 = progress.LineBar(3, "claims", unit="claim", estimate=lambda elapsed: None)
    b2.update(1)
    assert "remaining" not in b2.line(b2._t0 + 30.0)

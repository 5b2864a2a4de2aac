"""When progress is shown (maglev.progress): only to a person at a terminal. The decision is
tested by faking the terminal, not by timing anything."""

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


def test_quiet_into_a_pipe(terminal, monkeypatch):
    monkeypatch.setattr(progress, "_stderr", lambda: _Stream(False))
    assert not progress.enabled()
    assert isinstance(progress.bar(3, "x"), progress.NullBar)


def test_quiet_in_ci(terminal, monkeypatch):
    monkeypatch.setenv("CI", "true")
    assert not progress.enabled()


@pytest.mark.parametrize("kw", [{"quiet": True}, {"bars": False}])
def test_quiet_with_q_or_json(terminal, kw):
    progress.configure(**kw)
    assert not progress.enabled()
    assert isinstance(progress.bar(3, "x"), progress.NullBar)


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

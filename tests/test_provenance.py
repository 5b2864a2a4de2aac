"""A result's provenance names the commit of the code that produced it: ``+dirty`` when the
code (anything outside results/) has local changes, not when earlier results of the same
regeneration have."""

import subprocess

import pytest

from maglev import output


@pytest.fixture
def checkout(tmp_path, monkeypatch):
    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    git("config", "user.email", "t@example.org")
    git("config", "user.name", "t")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "claims.md").write_text("old\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", "-A")
    git("commit", "-qm", "start")
    monkeypatch.setattr(output, "source_checkout", lambda: tmp_path)
    return tmp_path


def test_a_regenerated_result_does_not_make_the_commit_dirty(checkout):
    clean = output._git_commit()
    assert clean and not clean.endswith("+dirty")
    (checkout / "results" / "claims.md").write_text("new\n")
    assert output._git_commit() == clean


def test_a_change_to_the_code_does(checkout):
    clean = output._git_commit()
    (checkout / "code.py").write_text("x = 2\n")
    assert output._git_commit() == clean + "+dirty"


def test_a_command_records_the_commit_it_started_at(checkout, monkeypatch):
    """A long run loads its code when it starts: a commit made while it runs must not be named
    as what produced it (a thorough run once named the tree at its end, 53e168e+dirty, for code
    it had loaded at d03eeca)."""
    calls = iter(["aaaa", "bbbb+dirty"])
    monkeypatch.setattr(output, "_git_commit", lambda: next(calls))
    output.pin_commit()
    try:
        assert output.provenance()["git_commit"] == "aaaa"
        assert output.provenance()["git_commit"] == "aaaa"
    finally:
        output.pin_commit(False)
    assert output.provenance()["git_commit"] == "bbbb+dirty"

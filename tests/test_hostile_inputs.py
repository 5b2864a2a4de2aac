"""Input files a command reads (a study spec, a scenario given with --from, a user's law module)
are refused in one line, exit 2, whatever they are: a device that never ends (/dev/zero), a FIFO
nobody writes to (which would block the open), a directory, a file too large to be an input, or
a law module that calls sys.exit while it is imported."""

import os

import pytest

from maglev import output
from maglev.cli import main

READERS = {"spec": lambda p: ["study", p], "--from": lambda p: ["simulate", "--from", p]}


def _refused(capsys, argv, *words):
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, (argv, rc, err)
    for w in words:
        assert w in err, (argv, err)


@pytest.mark.parametrize("flag", sorted(READERS))
def test_a_device_that_never_ends_is_refused_not_read(flag, capsys):
    _refused(capsys, READERS[flag]("/dev/zero"), flag, "not a regular file")


@pytest.mark.parametrize("flag", sorted(READERS))
def test_a_fifo_is_refused_without_blocking_on_it(flag, tmp_path, capsys):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    _refused(capsys, READERS[flag](str(fifo)), flag, "not a regular file")   # an open() would hang here


@pytest.mark.parametrize("flag", sorted(READERS))
def test_a_directory_or_a_missing_file_is_refused(flag, tmp_path, capsys):
    _refused(capsys, READERS[flag](str(tmp_path)), flag, "is a directory")
    _refused(capsys, READERS[flag](str(tmp_path / "none.toml")), flag, "no such file")


@pytest.mark.parametrize("flag", sorted(READERS))
def test_a_file_larger_than_any_input_is_refused(flag, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(output, "MAX_INPUT_BYTES", 1000)
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * 2000 + "\n")
    _refused(capsys, READERS[flag](str(big)), flag, "larger than")


def test_a_json_object_that_is_no_scenario_says_what_from_accepts(tmp_path, capsys):
    claims = tmp_path / "claims.json"   # what verify writes: a document, not a scenario
    claims.write_text('{"claims": [], "profile": "quick", "controller": "adaptive", "versions": {}}\n')
    _refused(capsys, ["simulate", "--from", str(claims)], "--from", "holds no scenario", "'claims'", "'params' or 'set'")
    typo = tmp_path / "typo.json"       # a parameter map with a misspelt name still names the parameter
    typo.write_text('{"plant.m11": 300}\n')
    _refused(capsys, ["simulate", "--from", str(typo)], "plant.m11: unknown parameter")


@pytest.mark.parametrize("text", ["[]\n", "", "\n\n"])
def test_a_from_file_without_records_says_so(text, tmp_path, capsys):
    empty = tmp_path / "empty.json"
    empty.write_text(text)
    _refused(capsys, ["simulate", "--from", str(empty)], "--from", "holds no records")
    assert "1..0" not in capsys.readouterr().err


def test_a_law_module_that_exits_at_import_is_a_refusal_naming_the_controller(tmp_path, capsys):
    law = tmp_path / "exits_at_import.py"
    law.write_text("import sys\nsys.exit(5)\n")
    _refused(capsys, ["simulate", "--controller", f"{law}:LAW"], "controller", "SystemExit: 5")


def test_an_error_line_never_echoes_a_huge_input(capsys):
    """A 10 000-character --set key came back whole in a 10 064-character error line."""
    rc = main(["simulate", "--set", "x" * 10_000 + "=1"])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and len(err) <= 1100 and "characters cut" in err


def test_an_out_path_with_a_name_too_long_is_refused_by_name(tmp_path, capsys):
    """ENAMETOOLONG from the start-up check was a write failure (exit 1) quoting all 5 000 characters."""
    _refused(capsys, ["simulate", "--t-end", "0.5", "--set", "reference.t_command=0.1", "--out",
                      str(tmp_path / ("x" * 5000))], "--out", "File name too long")
    _refused(capsys, ["simulate", "--t-end", "0.5", "--set", "reference.t_command=0.1", "--out",
                      str(tmp_path / ("y" * 300) / "z")], "--out", "File name too long")
    assert list(tmp_path.iterdir()) == []

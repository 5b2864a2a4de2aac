"""Every option of every maglev-ftc subcommand is documented: a one-line help that names its
default, and every subcommand's --help ends with examples (issue 13, item 3). The walk covers
the commands the packages register through the entry-point group maglev_ftc.commands, so a
new command cannot slip in undocumented."""

from __future__ import annotations

import argparse
import re

import pytest

from maglev import cli


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


PARSER = cli.build_parser()
COMMANDS = _subparsers(PARSER)


def test_the_entry_point_commands_are_walked():
    """The walk sees the packages' commands, not only the core's (else the checks below would
    pass on an empty list)."""
    names = {ep.name for ep in cli._command_entry_points()}
    assert {"verify", "reproduce", "study", "bench", "lmi"} <= names
    assert names | {"simulate", "params"} <= set(COMMANDS)


def _options(parser):
    for a in parser._actions:
        if isinstance(a, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        yield a


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_every_option_has_a_help_with_its_default(name):
    parser = COMMANDS[name]
    for a in _options(parser):
        label = f"maglev-ftc {name} {'/'.join(a.option_strings) or a.dest}"
        assert a.help and a.help is not argparse.SUPPRESS and a.help.strip(), f"{label}: no help"
        assert "\n" not in a.help, f"{label}: help is not one line"
        if a.option_strings and not isinstance(a, argparse._VersionAction):
            assert re.search(r"\bdefault: \S", a.help), f"{label}: help does not state its default: {a.help!r}"
        if a.default not in (None, False, argparse.SUPPRESS, []) and not isinstance(a.default, bool):
            assert str(a.default) in a.help, f"{label}: default {a.default!r} not in its help {a.help!r}"


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_help_ends_with_examples(name):
    text = COMMANDS[name].format_help().rstrip()
    tail = text[text.rfind("examples:"):] if "examples:" in text else ""
    lines = [ln.strip() for ln in tail.splitlines()[1:]]
    assert 2 <= len(lines) <= 3, f"maglev-ftc {name} --help: no 2-3 examples at the end"
    assert all(ln.startswith("maglev-ftc " + name) for ln in lines), lines


def test_top_level_options_are_documented():
    for a in _options(PARSER):
        assert a.help and ("default: " in a.help or a.option_strings == ["--version"]), a.option_strings


def test_version_names_the_package_and_numerics(capsys):
    with pytest.raises(SystemExit) as exc:
        PARSER.parse_args(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for pkg in ("maglev-ftc", "numba", "numpy", "scipy"):
        assert re.search(rf"{pkg} \d", out), (pkg, out)


def test_lmi_help_defaults_are_the_design_defaults():
    """The lmi help states DEFAULT's values without importing the solver stack at start-up; this
    keeps the two in step."""
    from lmi.design import DEFAULT

    helps = {a.dest: a.help for a in _options(COMMANDS["lmi"])}
    assert f"(default: {DEFAULT.varpi_min:g}," in helps["varpi_min"]
    assert f"(default: {DEFAULT.alpha:g}," in helps["alpha"]
    assert f"(default: {DEFAULT.structure}," in helps["structure"]

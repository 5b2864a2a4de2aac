"""Every reported command really reproduces its scenario through ``maglev.cli.main``."""

import json

from hypothesis import given, settings

from maglev.cli import main
from maglev.simulate import simulate
from verify.commands import command, parse_command
from maglev.experiments import experiment
from verify.space import THEOREM


def _run(cmd, capsys):
    capsys.readouterr()
    assert main(parse_command(cmd) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_paper_experiment_command_reproduces(capsys):
    sc = experiment(2, 2)
    doc = _run(command(sc), capsys)
    assert doc["magnets"] == simulate(sc).metrics["magnets"]


@settings(max_examples=5)
@given(THEOREM.strategy())
def test_random_scenario_command_reproduces(u):
    import io
    import contextlib

    sc = THEOREM.scenario(u)
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(parse_command(command(sc)) + ["--json"]) == 0
    doc = json.loads(buf.getvalue())
    m = simulate(sc).metrics
    assert doc["status"] == m["status"] and doc["magnets"] == m["magnets"]


def test_not_a_command_is_refused():
    import pytest

    with pytest.raises(ValueError, match="maglev-ftc"):
        parse_command("python -m something")

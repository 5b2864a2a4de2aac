"""Study specs past their shape limits (studies.spec.check_limits) are refused in one line
before any work: nesting deeper than MAX_SPEC_DEPTH (down to a depth the TOML reader itself
cannot read), an array longer than MAX_SPEC_LIST, more than MAX_SPEC_ENTRIES entries, a string
longer than MAX_SPEC_STRING, an integer past Python's 4 300-digit limit, a metric named twice."""

from __future__ import annotations

import pytest

from maglev.cli import main
from studies import spec as S

HEAD = 'question = "q"\n[sampler]\nkind = "grid"\n[dimensions."fault_left.degree"]\n'

CASES = {
    "10 000-deep array": ('question = "q"\nx = ' + "[" * 10_000 + "]" * 10_000 + "\n", "levels deep"),
    "3 000-deep inline table": ('question = "q"\nx = ' + "{b = " * 3000 + "1" + "}" * 3000 + "\n", "levels deep"),
    "a 12-deep array the reader can read": ('question = "q"\nx = ' + "[" * 12 + "]" * 12 + "\n", "levels deep"),
    "a values list past the limit": (HEAD + "values = [" + ",".join(["0.5"] * (S.MAX_SPEC_LIST + 1)) + "]\n",
                                     "entries, at most"),
    "metrics x 20 000": (HEAD + 'values = [0.5]\n[output]\nmetrics = [' + ",".join(['"min_gap_m_1"'] * 20_000) + "]\n",
                         "entries, at most"),
    "a metric named twice": (HEAD + 'values = [0.5]\n[output]\nmetrics = ["tail_error_m_1", "tail_error_m_1"]\n',
                             "twice"),
    "points of 5 000 digits": ('question = "q"\n[sampler]\nkind = "grid"\n[dimensions."fault_left.degree"]\n'
                               "low = 0.1\nhigh = 0.9\npoints = " + "9" * 5000 + "\n", "4 300 digits"),
    "a 20 000-character question": ('question = "' + "q" * 20_000 + '"\n' + HEAD[len('question = "q"\n'):]
                                    + "values = [0.5]\n", "characters, at most"),
}


@pytest.mark.parametrize("text, word", list(CASES.values()), ids=list(CASES))
def test_a_spec_past_its_limits_is_refused_in_one_line_before_any_work(text, word, tmp_path, capsys, monkeypatch):
    import studies.study as study

    def tripwire(*a, **k):
        raise AssertionError("the study started")

    monkeypatch.setattr(study, "run_study", tripwire)
    path = tmp_path / "spec.toml"
    path.write_text(text)
    assert main(["study", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and word in err and len(err) < 400, err
    assert not (tmp_path / "out").exists()


def test_the_limits_function_walks_without_recursion():
    deep: list = []
    node = deep
    for _ in range(50_000):
        node.append([])
        node = node[0]
    with pytest.raises(S.SpecError, match="levels deep"):
        S.check_limits({"x": deep})


def test_every_builtin_spec_is_inside_the_limits():
    import tomllib

    for name in S.builtin_names():
        S.check_limits(tomllib.loads(S.builtin_path(name).read_text()))

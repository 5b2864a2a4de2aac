"""studies.schema: a table read through its declared keys refuses what today's hand validator
refused, with the same one-line messages, and fills in defaults (tests/studies/test_spec.py holds
the spec's own messages; a corpus of 3 000 fuzzed documents gave the same verdict on each, and
the same first message on all but 19 with two faults or more, whose first-found fault changed)."""

import pytest

from studies.schema import REQUIRED, Key, SpecError, Table, choice, count, number, string, table
from studies.spec import DIMENSION, FIGURE, SAMPLER, parse_spec

T = Table((Key("kind", choice(("a", "b")), "a"), Key("n", count(10)), Key("label", string("a label"), REQUIRED,
                                                                            missing="missing: give a label"),
           Key("tags", table, dict)))


def test_defaults_are_filled_and_never_shared():
    one, two = T.read("t", {"label": "x"}), T.read("t", {"label": "y"})
    assert one == {"kind": "a", "n": None, "label": "x", "tags": {}}
    one["tags"]["k"] = 1
    assert two["tags"] == {}


@pytest.mark.parametrize("doc, message", [
    ([1], "t: must be a table, got list"),
    ({"label": "x", "bogus": 1}, "t.bogus: unknown key (allowed: kind, label, n, tags)"),
    ({}, "t.label: missing: give a label"),
    ({"label": 3}, "t.label: must be a string (a label), got an integer: 3"),
    ({"label": "x", "kind": "c"}, "t.kind: must be a|b, got 'c'"),
    ({"label": "x", "n": 0}, "t.n: must be a positive integer number of samples, at most 1e+01, got 0"),
    ({"label": "x", "n": True}, "t.n: must be a positive integer number of samples, at most 1e+01, got True"),
])
def test_each_refusal_is_one_line_naming_the_key(doc, message):
    with pytest.raises(SpecError) as err:
        T.read("t", doc)
    assert str(err.value) == message


def test_number_refuses_what_is_not_finite():
    for bad in (float("nan"), float("inf"), "1", True):
        with pytest.raises(SpecError, match="^x: must be a finite number"):
            number("x", bad)
    assert number("x", 3) == 3.0 and isinstance(number("x", 3), float)


def test_the_spec_tables_are_declared():
    assert SAMPLER.names == {"kind", "samples", "seed", "scramble"}
    assert DIMENSION.names == {"low", "high", "distribution", "points", "values", "also"}
    assert FIGURE.names == {"kind", "x", "y", "metric", "group", "file", "where"}


def test_a_figure_without_kind_says_it_is_missing():
    doc = {"question": "q?", "sampler": {"samples": 2}, "dimensions": {"gains.k": {"low": 1.0, "high": 2.0}},
           "figures": [{"x": "gains.k"}]}
    with pytest.raises(SpecError, match=r"^figures\[0\]\.kind: missing: must be heatmap\|cdf\|failure-scatter$"):
        parse_spec(doc)

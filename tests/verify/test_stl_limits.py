"""The STL parser's limits (verify.stl_parser): no formula reaches Python's recursion limit; past
a documented length, nesting or tree depth a formula is refused in one line naming the limit,
which never echoes more than a short prefix of the formula; an inverted or NaN window is
refused. The claims' own formulas stay well inside the limits."""

from __future__ import annotations

import pytest

from maglev.errors import UsageError
from verify import stl
from verify.stl_parser import MAX_FORMULA_CHARS, MAX_NESTING, MAX_TREE_DEPTH, SHOWN_CHARS

OK = "z1 <= 1"

#: The campaign's cases (issue 26): each was a RecursionError traceback of up to 3 000 lines.
CAMPAIGN = {
    "200 nested parentheses": "(" * 200 + OK + ")" * 200,
    "10 000 nots": "not " * 10_000 + OK,
    "10 000 unary minuses": "-" * 10_000 + OK,
    "3 000 nested abs": "abs(" * 3000 + "z1" + ")" * 3000 + " <= 1",
    "a 5 000-term implies chain": " implies ".join([OK] * 5000),
    "a flat 50 000-term sum": " + ".join(["z1"] * 50_000) + " <= 1",
}

#: Variants inside the length limit, so that the nesting and depth limits are what refuses them.
WITHIN_LENGTH = {
    "41 nested parentheses": "(" * (MAX_NESTING + 1) + OK + ")" * (MAX_NESTING + 1),
    "2 000 nots": "not " * 2000 + OK,
    "5 000 unary minuses": "-" * 5000 + OK,
    "1 000 nested abs": "abs(" * 1000 + "z1" + ")" * 1000 + " <= 1",
    "a 300-term implies chain": " implies ".join([OK] * 300),
    "a 2 000-term sum": " + ".join(["z1"] * 2000) + " <= 1",
    "a 3 000-term product in a bound": "always[" + "*".join(["1"] * 3000) + " : T](z1 <= 1)",
    "nested not and parentheses": "(not " * 500 + OK + ")" * 500,
}


@pytest.mark.parametrize("text", list(CAMPAIGN.values()) + list(WITHIN_LENGTH.values()),
                         ids=list(CAMPAIGN) + list(WITHIN_LENGTH))
def test_a_pathological_formula_is_refused_in_one_short_line(text):
    with pytest.raises(UsageError) as info:
        stl.parse(text)
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 2 * SHOWN_CHARS + 250
    assert any(w in msg for w in ("characters, at most", "levels deep"))


def test_inside_the_limits_nesting_and_chains_parse():
    stl.parse("(" * (MAX_NESTING - 2) + OK + ")" * (MAX_NESTING - 2))
    stl.parse("not " * (MAX_NESTING - 1) + OK)
    stl.parse(" + ".join(["z1"] * (MAX_TREE_DEPTH // 2)) + " <= 1")
    stl.parse(" implies ".join([OK] * (MAX_TREE_DEPTH // 4)))


def test_every_claim_formula_is_inside_the_limits():
    from verify.claims import space_formulas

    for space in ("theorem", "paper-gains", "global", "full-model"):
        try:
            formulas = space_formulas(space)
        except (KeyError, ValueError):
            continue
        for text in formulas.values():
            assert len(text) < MAX_FORMULA_CHARS / 10
            stl.parse(text)


@pytest.mark.parametrize("text, word", [
    ("always[5 : 1](z1 <= 1)", "inverted"),
    ("eventually[2 * 3 : 5](z1 <= 1)", "inverted"),
    ("always[1e999 - 1e999 : 1](z1 <= 1)", "not a number"),
    ("always[0 : 1e999 - 1e999](z1 <= 1)", "not a number"),
    # these were accepted, and "not falsified" by any run: no run reaches the window
    ("always[0 / 0 : 0 / 0](z1 <= 1)", "infinite"),
    ("eventually[1e308 * 10 : 1e308 * 10](z1 <= 1)", "infinite"),
    ("always[0 : 1e308 * 10](z1 <= 1)", "infinite"),
    ("always[-5 : -1](z1 <= 1)", "before t = 0"),
    ("(z1 <= 1) and eventually[0 - 3 : 0 - 2](z1 <= 1)", "before t = 0"),
])
def test_an_inverted_or_nan_window_is_refused(text, word):
    with pytest.raises(UsageError, match=word):
        stl.parse(text)


def test_a_window_of_constants_is_checked_for_each_scenario():
    """``[T : 1]`` is inverted for any horizon above 1 s: refused when the monitors resolve it
    for a scenario, before any simulation."""
    from maglev import Scenario
    from maglev.registry import get_law
    from verify.stl_compiler import _Template

    tpl = _Template({"f": stl.parse("always[T : 1](z1 <= 1)")}, get_law("adaptive"))
    with pytest.raises(UsageError, match="inverted"):
        tpl.program(Scenario())
    tpl = _Template({"f": stl.parse("always[0 - T : 0 - 1](z1 <= 1)")}, get_law("adaptive"))
    with pytest.raises(UsageError, match="before t = 0"):
        tpl.program(Scenario())


def test_an_error_never_echoes_a_long_formula():
    text = "always(" + " and ".join(["z1 <= 1"] * 700) + " and ?)"
    assert len(text) < MAX_FORMULA_CHARS
    with pytest.raises(UsageError) as info:
        stl.parse(text)
    assert len(str(info.value)) < 2 * SHOWN_CHARS + 200 and "characters)" in str(info.value)


def test_the_public_names_stay_importable_from_verify_stl():
    for name in ("Formula", "parse", "Monitors", "SYMBOLS", "ALIASES", "rtamt_robustness", "rtamt_text", "trace",
                 "record", "Trace", "robustness", "oracle_trace", "signals_of", "check_signals",
                 "ROBUSTNESS_PREFIX", "robustness_key", "RTAMT_INSTALL", "_import_rtamt"):
        assert hasattr(stl, name), name

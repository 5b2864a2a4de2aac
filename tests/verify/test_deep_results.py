"""The committed deep profile (results/verify/deep) against the committed quick profile
(results/verify): the same verdicts, and no kind of failure the deep sample found that the
quick profile does not meet too, in its own sample or in the corpus (verify/corpus.py).

When a deep run finds a failure the quick profile misses, the fix is a corpus entry (the deep
report lists candidates per claim and space: ``bounds.spaces[].corpus_candidates``), never a
change to a sample size or seed chosen to make the two agree.
"""

import json

import pytest

from maglev.output import repo_root

RESULTS = repo_root() / "results" / "verify"
DEEP = RESULTS / "deep" / "claims.json"

pytestmark = pytest.mark.skipif(
    not DEEP.exists(), reason="results/verify/deep is not committed yet (maglev-ftc verify --profile deep)")


def _docs():
    return json.loads((RESULTS / "claims.json").read_text()), json.loads(DEEP.read_text())


def test_deep_run_has_1e5_samples_per_space_and_its_wall_time():
    _, deep = _docs()
    assert deep["profile"] == "deep" and deep["run"]["seconds"] > 0 and "deep" in deep["run"]
    whole: dict[str, int] = {}
    for c in deep["claims"]:
        for sp in (c.get("bounds") or {}).get("spaces", []):
            if sp["population"] == "every sample of the space":
                whole[sp["space"]] = max(whole.get(sp["space"], 0), sp["random_samples"])
            else:  # a claim on part of a space (both-actuators: both sides faulty) counts its part
                assert 0 < sp["random_samples"] < 100_000, (c["id"], sp["space"], sp["population"])
    assert set(whole) == {"theorem", "paper-gains", "global", "full-model"}, whole
    assert all(n >= 100_000 for n in whole.values()), whole


def test_quick_verdicts_equal_the_deep_verdicts():
    quick, deep = _docs()
    q = {c["id"]: c["verdict"] for c in quick["claims"]}
    differ = {c["id"]: (q.get(c["id"]), c["verdict"]) for c in deep["claims"] if q.get(c["id"]) != c["verdict"]}
    assert not differ, f"quick vs deep verdicts differ: {differ}; add the deep failures to verify/corpus.py"


def test_every_kind_of_deep_failure_is_met_by_the_quick_profile():
    quick, deep = _docs()
    qb = {(c["id"], sp["space"]): sp for c in quick["claims"] for sp in (c.get("bounds") or {}).get("spaces", [])}
    missed = []
    for c in deep["claims"]:
        for sp in (c.get("bounds") or {}).get("spaces", []):
            mine = qb.get((c["id"], sp["space"]))
            assert mine is not None, f"{c['id']} on {sp['space']}: no bounds in the quick results"
            if sp["stated"]["failed"] and not (mine["stated"]["failed"] or mine["corpus"]["failed"]):
                missed.append((c["id"], sp["space"], "a failure"))
            if sp["implicit"]["failed"] and not (mine["implicit"]["failed"]
                                                 or mine["corpus"]["failed_meeting_implicit_premises"]):
                missed.append((c["id"], sp["space"], "a failure meeting every implicit premise"))
    assert not missed, f"the quick profile misses what deep found: {missed}; add deep's corpus_candidates"

"""The committed study results match the committed code: same spec hash, and the samples stored
whole in each summary.json re-simulate to the same status and metrics."""

import json
import math
from pathlib import Path

import pytest

from maglev.output import repo_root
from studies.runner import evaluate
from studies.spec import builtin_names, builtin_path, load_spec, updates_for

RESULTS = repo_root() / "results" / "studies"
SUMMARIES = sorted(p for p in RESULTS.glob("*/summary.json") if p.parent.name in builtin_names())


def test_every_builtin_study_has_committed_results():
    done = {p.parent.name for p in SUMMARIES}
    missing = sorted(set(builtin_names()) - done)
    assert not missing, f"no results/studies/<name>/summary.json for {missing}: run 'maglev-ftc study NAME'"


@pytest.mark.parametrize("path", SUMMARIES, ids=lambda p: p.parent.name)
def test_committed_summary_matches_the_code(path):
    s = json.loads(path.read_text())
    spec = load_spec(builtin_path(path.parent.name))
    if s["spec"]["sampler"]["samples"] != spec.sampler.samples or s["root_seed"] != spec.sampler.seed:
        spec = spec.with_overrides(samples=s["spec"]["sampler"]["samples"], seed=s["root_seed"])
    assert s["spec_hash"] == spec.hash(), "the spec's design changed since its results were made: rerun the study"
    assert s["spec_full_hash"] == spec.full_hash(), "the spec changed: re-analyse with 'maglev-ftc study NAME --resume'"
    for f in s["figures"]:
        assert (path.parent / f).is_file()
    assert (path.parent / "README.md").read_text().count(s["question"][:40]) == 1
    base = spec.base_scenario()
    rows = s["check_samples"]
    assert rows
    scs = []
    for r in rows:
        upd = updates_for(spec, {d: r[d] for d in spec.dimension_names}, r["seed"])
        scs.append(base.with_updates(upd))
    got = evaluate(scs, n_jobs=1)
    for r, g in zip(rows, got):
        assert g["status"] == r["status"], r["sample"]
        for m in spec.metrics:
            want, have = r[m], g[m]
            if want is None or (isinstance(want, float) and math.isnan(want)):
                assert math.isnan(have), (r["sample"], m)
            else:
                assert have == pytest.approx(want, rel=1e-9, abs=1e-15), (r["sample"], m)

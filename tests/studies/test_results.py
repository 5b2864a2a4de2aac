"""The committed study results match the committed code: same spec hash, and the samples stored
whole in each summary.json re-simulate to the same status and metrics.

The same check runs on a study made here and now (``test_the_check_holds_for_a_fresh_run``), so
that the committed results, once regenerated, are known to pass it."""

import json
import math
from pathlib import Path

import pytest

from maglev.output import repo_root
from studies.runner import evaluate
from studies.spec import builtin_names, builtin_path, load_spec, resolve_spec, updates_for
from studies.study import run_study

RESULTS = repo_root() / "results" / "studies"
SUMMARIES = sorted(p for p in RESULTS.glob("*/summary.json") if p.parent.name in builtin_names())


def test_every_builtin_study_has_committed_results():
    done = {p.parent.name for p in SUMMARIES}
    missing = sorted(set(builtin_names()) - done)
    assert not missing, f"no results/studies/<name>/summary.json for {missing}: run 'maglev-ftc study NAME'"


def _check_summary(path: Path) -> None:
    """A study's summary.json (in a directory named after the built-in study) against the code."""
    s = json.loads(path.read_text())
    spec = load_spec(builtin_path(path.parent.name))
    sm = s["spec"]["sampler"]
    # the run's --samples (N, or a grid's total) and --seed, if it overrode the spec's
    samples = sm["grid_total"] if sm["kind"] == "grid" else sm["samples"]
    if samples != (spec.sampler.grid_total if sm["kind"] == "grid" else spec.sampler.samples) \
            or s["root_seed"] != spec.sampler.seed:
        spec = spec.with_overrides(samples=samples, seed=s["root_seed"])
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


@pytest.mark.parametrize("path", SUMMARIES, ids=lambda p: p.parent.name)
def test_committed_summary_matches_the_code(path):
    _check_summary(path)


def test_the_check_holds_for_a_fresh_run(tmp_path):
    # a grid study run with --samples (its total), so the override path is exercised too
    run = run_study(resolve_spec("liftoff").with_overrides(samples=12), tmp_path / "liftoff", n_jobs=1,
                    progress=False)
    s = json.loads((run.out_dir / "summary.json").read_text())
    assert len(s["check_samples"]) == 4 and {r["status"] for r in s["check_samples"]} >= {"ok"}
    _check_summary(run.out_dir / "summary.json")

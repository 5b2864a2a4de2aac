"""The bench's "law from outside" is the built-in adaptive law's module copied into a user's
file: it must import as a file law (no relative import left: the section once failed the whole
bench with 'attempted relative import', after the law's module took an import from
maglev.interface that the copy's list of replacements did not name) and run as the built-in one."""

from maglev import simulate
from maglev.experiments import experiment
from verify.bench.sections import _external_copy


def test_the_copied_law_imports_from_its_file_and_runs_as_the_built_in_one(tmp_path):
    spec = _external_copy(tmp_path)
    text = (tmp_path / "maglev_bench_external_law.py").read_text()
    assert "from .." not in text and "from ." not in text
    sc = experiment(1, 2)
    built = simulate(sc, record=False).flat
    ext = simulate(sc.with_updates({"controller": spec}), record=False).flat
    for key in ("peak_error_pct_after_fault_1", "tail_error_m_1", "steps"):
        assert ext[key] == built[key], key

"""The kernel cache's key is the hash of the sources this process compiles, not of the files on
disk now: a process that imported one version of the core must not write its kernel under the
key of a version edited since (that once poisoned the cache: a long study's worker, started
before an edit, wrote an old-code kernel under the new key and later processes loaded it)."""

import shutil

from maglev import kernelgen as K
from maglev.registry import get_law, get_plant


def test_editing_the_core_on_disk_does_not_change_this_process_key(tmp_path, monkeypatch):
    plant, law = get_plant("simplified"), get_law("adaptive")
    key = K.source_key(plant, law)
    for name in K._CORE_SOURCES:
        shutil.copy(K._HERE / name, tmp_path / name)
    (tmp_path / "signals.py").write_text((tmp_path / "signals.py").read_text() + "\nEDITED = 1\n")
    monkeypatch.setattr(K, "_HERE", tmp_path)  # where a re-read would now find the edit
    assert K.source_key(plant, law) == key


def test_the_key_covers_the_compiled_code_of_the_plant_and_the_law():
    plant, law = get_plant("simplified"), get_law("adaptive")
    assert K.source_key(plant, law) != K.source_key(plant, get_law("passive"))
    assert K.source_key(plant, law) != K.source_key(get_plant("full"), law)
    assert K._code_bytes(law.control.py_func.__code__) == K._code_bytes(law.control.py_func.__code__)


def test_the_integration_alone_takes_the_full_runs_steps():
    """The bench's integration-only entry point (an observer that does nothing) integrates the
    same trajectory: the observer never changes a step."""
    import numpy as np

    from maglev import simulate
    from maglev.experiments import experiment
    from maglev.simulate import flat_metrics, kernel, metric_names, pack

    sc = experiment(1, 2)
    pk = pack(sc)
    names = metric_names(pk.law)
    M = np.zeros((1, len(names)))
    kernel(sc).run_integration_only(pk.P, pk.L, M)
    bare, full = flat_metrics(M[0], names, sc), simulate(sc, record=False).flat
    for key in ("steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations", "t_event"):
        assert bare[key] == full[key], key

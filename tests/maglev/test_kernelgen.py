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

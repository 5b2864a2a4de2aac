"""maglev.lazy_emission: while deferring, a library's machine code is emitted only where an
address in it is asked for, and what runs computes what numba's eager build computes."""

from __future__ import annotations

import ctypes
import subprocess
import sys
import textwrap

import numba as nb
import numpy as np
import pytest

from maglev import kernelgen, lazy_emission

pytestmark = pytest.mark.skipif(not lazy_emission.available(),
                                reason="this numba release is built as numba does (no deferral)")

_leaf = nb.njit(cache=False, error_model="numpy", _nrt=False, no_cpython_wrapper=True)


def _tree():
    """A fresh three-level tree like the core's: two leaves without a CPython wrapper (one large
    enough to stay a call) under an entry point with one, and a cfunc beside them."""

    @_leaf
    def inner(a, t):
        s = 0.0
        for i in range(a.shape[0]):
            s = s * 0.5 + a[i] * t
            if s > 1e3:
                s = s / 3.0
            a[i] = s
        return s

    @_leaf
    def middle(a, t):
        return inner(a, t) + inner(a, 2.0 * t)

    @nb.njit(cache=False)
    def entry(a, t):
        return middle(a, t) - inner(a, t)

    @nb.cfunc("float64(float64)", cache=False)
    def scale(x):
        return 3.0 * x + 1.0

    return inner, middle, entry, scale


def _library(dispatcher):
    return next(iter(dispatcher.overloads.values())).library


def test_a_tree_compiled_while_deferring_emits_its_entry_alone_and_computes_the_eager_builds_bits():
    a0 = np.random.default_rng(3).standard_normal(257)
    with lazy_emission.deferring:
        inner, middle, entry, scale = _tree()  # the cfunc compiles here, the rest at the call
        a = a0.copy()
        got = entry(a, 0.7)
        address = scale.address
    # the leaves were linked into the entry's module and never emitted on their own
    assert _library(inner).__dict__.get("_maglev_deferred") is True
    assert _library(middle).__dict__.get("_maglev_deferred") is True
    assert "_maglev_deferred" not in _library(entry).__dict__
    # ... while a cfunc, whose address is asked for, was
    assert address and ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_double)(address)(2.0) == 7.0
    # the same tree built as numba builds it, outside the deferral: the same bits
    e_inner, _, e_entry, _ = _tree()
    b = a0.copy()
    want = e_entry(b, 0.7)
    assert "_maglev_deferred" not in _library(e_inner).__dict__
    assert got == want and np.array_equal(a, b)


def test_a_library_deferred_is_emitted_when_its_address_is_asked_for_after_the_deferral():
    inner, middle, entry, _ = _tree()
    with lazy_emission.deferring:
        entry(np.ones(4), 1.0)
    lib = _library(middle)
    assert lib.__dict__.get("_maglev_deferred") is True
    name = next(f.name for f in lib._final_module.functions if f.name.startswith("cfunc.") and not f.is_declaration)
    assert lib.get_pointer_to_function(name) != 0  # emitted now, on demand
    assert "_maglev_deferred" not in lib.__dict__
    assert lib.get_pointer_to_function("no such symbol") == 0


_CACHED = """\
import numba as nb, numpy as np
from maglev import lazy_emission

@nb.njit(cache=False, _nrt=False, no_cpython_wrapper=True)
def leaf(a):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * (i + 1)
    return s

@nb.njit(cache=True, no_cpython_wrapper=True)
def cached_leaf(a):  # cached, and no address ever asked for (a law unit's control is one)
    return leaf(a) + 1.0

@nb.njit(cache=True)
def entry(n):
    a = np.arange(n) * 0.5
    return cached_leaf(a)

@nb.njit(cache=False)
def again(n):  # compiled in each process: it finds cached_leaf in the cache, if it is there
    return cached_leaf(np.arange(n) * 0.5)

with lazy_emission.deferring:
    assert entry(100) == again(100)
    print(entry(100), sum(entry.stats.cache_hits.values()), sum(cached_leaf.stats.cache_hits.values()))
"""


def test_an_entry_point_cached_while_deferring_loads_from_the_cache_and_runs(tmp_path):
    """The cache keeps the entry's object and the object of a cached function without a CPython
    wrapper (emitted when numba serializes it, nothing having asked for its address); a second
    process loads both, inside the deferral too, and runs them."""
    (tmp_path / "cached_tree.py").write_text(_CACHED)
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": ":".join([str(tmp_path)] + sys.path)}
    outs = [subprocess.run([sys.executable, "-c", "import cached_tree"], capture_output=True, text=True,
                           env=env, timeout=300) for _ in range(2)]
    for res in outs:
        assert res.returncode == 0, res.stderr
    (v1, *hits1), (v2, *hits2) = (res.stdout.split() for res in outs)
    assert float(v1) == float(v2) == sum(0.5 * i * (i + 1) for i in range(100)) + 1.0
    assert (hits1, hits2) == (["0", "0"], ["1", "1"])  # compiled, then loaded


def test_an_untested_numba_release_is_built_as_numba_does_and_the_key_says_how_the_core_was_built(monkeypatch):
    monkeypatch.setattr(lazy_emission, "TESTED_NUMBA", ())
    assert not lazy_emission.available()
    with lazy_emission.deferring:
        assert lazy_emission._active == 0
    key = kernelgen.core_key()
    monkeypatch.setattr(kernelgen, "_HOW_BUILT", b"lazy emission False")
    assert kernelgen.core_key() != key


def test_the_deferral_counts_its_entries_across_nesting():
    with lazy_emission.deferring:
        with lazy_emission.deferring:
            assert lazy_emission._active == 2
        assert lazy_emission._active == 1
    assert lazy_emission._active == 0

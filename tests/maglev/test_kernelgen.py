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
    """The bench's integration alone (the run of a record flagged by Kernel.integration_only,
    nothing observed) integrates the same trajectory: the observer never changes a step."""
    import numpy as np

    from maglev import simulate
    from maglev.experiments import experiment
    from maglev.simulate import flat_metrics, kernel, metric_names, pack, signal_names

    sc = experiment(1, 2)
    pk = pack(sc)
    names = metric_names(pk.law)
    M = np.zeros((1, len(names)))
    k = kernel(sc)
    k.run(k.integration_only(pk.P), pk.L, np.zeros((0, len(signal_names(pk.law)))), M, 0, 1)
    bare, full = flat_metrics(M[0], names, sc), simulate(sc, record=False).flat
    for key in ("steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations", "t_event"):
        assert bare[key] == full[key], key


def test_a_batch_with_a_bdf_record_runs_through_the_entry_that_has_bdf(monkeypatch):
    """solve_bdf is its own compile (run_bdf): Kernel.run takes it exactly when a record of the
    range asks for bdf, the core's run otherwise (whose driver refuses bdf, tests/maglev/
    test_integrate.py), so neither a silent Tsit5 nor a compile nobody asked for."""
    import numpy as np

    from maglev import integrate as I
    from maglev.experiments import experiment
    from maglev.simulate import kernel, pack

    k = kernel(experiment(1, 2))
    calls = []
    monkeypatch.setattr(k, "_call", lambda name, *args: calls.append(name))
    pk = pack(experiment(1, 2))
    P, Lr = np.concatenate([pk.P] * 3), np.concatenate([pk.L] * 3)
    k.run(P, Lr, None, None, 0, 3, F=0)
    P["method"][1] = I.METHOD_BDF
    for first, last in ((0, 1), (0, 2), (2, 3)):
        k.run(P, Lr, None, None, first, last, F=0)
    assert calls == ["run", "run", "run_bdf", "run"]



def test_the_core_is_compiled_with_its_own_codegen_settings_and_they_are_restored(monkeypatch):
    """A core entry point's first call in a process, by the wrapper or typed ahead by
    Kernel.compiled, runs under kernelgen.CORE_CODEGEN (the loop vectorizer off), whatever numba's
    config says, with the libraries' machine code deferred (maglev.lazy_emission); the config is
    back after, also after a failure, and nested first calls restore it only at the outermost.
    The settings are part of the core's key."""
    import contextlib

    import numpy as np
    from numba.core import config

    from maglev.experiments import experiment
    from maglev.simulate import kernel

    from maglev import lazy_emission

    monkeypatch.setattr(config, "LOOP_VECTORIZE", 1)
    k = kernel(experiment(1, 2))
    seen, deferred = [], []

    class Entry:
        def __call__(self, *args):
            seen.append(("call", config.LOOP_VECTORIZE))
            deferred.append(lazy_emission._active > 0 or not lazy_emission.available())
            if args and args[0] == "fail":
                raise RuntimeError("failed")
            if args and args[0] == "nested":
                k._call("inner")
                seen.append(("after the inner call", config.LOOP_VECTORIZE))
            return 7

        def compile(self, sig):
            seen.append(("compile", config.LOOP_VECTORIZE, str(sig)))

    monkeypatch.setattr(k, "_entry", lambda name: (Entry(), contextlib.nullcontext()))
    assert k._call("x", 1.0) == 7
    assert k.compiled("x", np.zeros(3), 0.5) is not None
    try:
        k._call("x", "fail")
    except RuntimeError:
        pass
    k._call("x", "nested")
    assert seen == [("call", 0), ("compile", 0, "(Array(float64, 1, 'C', False, aligned=True), float64)"),
                    ("call", 0), ("call", 0), ("call", 0), ("after the inner call", 0)]
    assert config.LOOP_VECTORIZE == 1
    assert deferred == [True] * 4 and lazy_emission._active == 0
    key = K.core_key()
    monkeypatch.setitem(K.CORE_CODEGEN, "LOOP_VECTORIZE", 1)
    assert K.core_key() != key


_DOWNSTREAM_LAW = """\
# {tag}: a new law each time the test runs (its unit's key hashes its source)
from dataclasses import dataclass
from maglev.registry import Law, law_function
from maglev.sections import Section, param

@dataclass(frozen=True)
class P(Section):
    SECTION = "downstreampd"
    kp: float = param({kp}, "A/m", "proportional gain", ("range", 0.0, 1e7))

@law_function
def control(t, meas, ref, lp, xs, dxs, out):
    for j in range(2):
        out[j] = 22.2 * meas[4 + j] / 0.012 + lp.kp * (meas[2 * j] - ref[0]) + 300.0 * (meas[2 * j + 1] - ref[1])

LAW = Law(name="downstreampd", params=P, control=control)
"""


def _first_run(folder, env):
    import subprocess
    import sys
    import time

    code = ("import sys; sys.path.insert(0, %r); from maglev import Scenario, simulate; "
            "print(simulate(Scenario().with_updates({'controller': 'downstream_pkg.law:LAW', 'solver.t_end': 3.0}), "
            "record=False).status)" % str(folder))
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return time.perf_counter() - t0, res.stderr


def test_a_downstream_law_package_edited_compiles_its_unit_alone(tmp_path):
    """A new law package in a temporary directory: its first run compiles its unit (and the
    kernel's core, if this cache has never held it); after an edit of one default value, the
    next run compiles the law's unit and nothing else: one new compiled module, the law's (each
    compiled module leaves a ``.built`` marker beside it in the cache). The wall times are
    printed for the log, not asserted (the bench measures them)."""
    import os

    pkg = tmp_path / "downstream_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    kernels = K.cache_root() / "kernels"
    env = {**os.environ, "MAGLEV_FTC_CACHE_DIR": str(K.cache_root())}

    def built():
        """The cache's built modules, but what other tests may compile beside this one with -n 2
        on a cold cache: other laws' units (a 'maglev_law_ism_...' did) and the core's entries
        other than its run, compiled on first use by whoever needs them (a '....next_breakpoint'
        did); the core's run and this law's and the plant's units stay counted."""
        def theirs(name: str) -> bool:
            return ((name.startswith("maglev_law_") and not name.startswith("maglev_law_downstreampd_"))
                    or (name.startswith("maglev_core_") and not name.endswith(".run.built")))
        return {m.name for m in kernels.glob("*.built") if not theirs(m.name)}

    import uuid

    tag = uuid.uuid4().hex
    (pkg / "law.py").write_text(_DOWNSTREAM_LAW.format(kp=2000.0, tag=tag))
    first, _ = _first_run(tmp_path, env)
    before = built()
    assert any(name.startswith("maglev_law_downstreampd_") for name in before)
    (pkg / "law.py").write_text(_DOWNSTREAM_LAW.format(kp=2500.0, tag=tag))
    edited, err = _first_run(tmp_path, env)
    new = built() - before
    assert len(new) == 1 and next(iter(new)).startswith("maglev_law_downstreampd_"), (new, err)
    again, _ = _first_run(tmp_path, env)
    assert built() - before == new  # cached now: nothing compiled
    print(f"downstream law: first run {first:.1f} s, after an edit {edited:.1f} s, cached {again:.1f} s")


def test_a_compile_that_takes_long_is_said_on_stderr_with_its_time(tmp_path, monkeypatch, capsys):
    """The first use of a module says so once its compile has taken NOTICE_AFTER_S (here 0 s),
    and how long it took; a module already built says nothing."""
    monkeypatch.setattr(K._FirstUse, "NOTICE_AFTER_S", 0.0)
    path = tmp_path / "unit.py"
    with K._FirstUse(path, "the law 'x'"):
        import time

        time.sleep(0.2)  # the timer thread speaks meanwhile
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "maglev-ftc: compiling the law 'x', first use ..."
    assert err[1].startswith("maglev-ftc: compiled the law 'x' in ") and path.with_suffix(".built").exists()
    with K._FirstUse(path, "the law 'x'"):
        pass
    assert capsys.readouterr().err == ""


def test_a_module_another_process_is_compiling_is_waited_for_not_compiled_again(tmp_path, monkeypatch, capsys):
    """Two processes of one installation starting on the same uncompiled module (a report's
    second worker, a study's pool): the second waits for the first's lock, then finds the module
    built and does not build it again, and says whose compile it waited for."""
    import subprocess
    import sys
    import time

    monkeypatch.setattr(K._FirstUse, "NOTICE_AFTER_S", 0.0)
    path = tmp_path / "unit.py"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from pathlib import Path; from maglev import kernelgen as K\n"
         f"with K._FirstUse(Path({str(path)!r}), 'x'):\n"
         "    print('holding', flush=True); time.sleep(1.5)\n"],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert holder.stdout.readline().strip() == "holding"
        t0 = time.perf_counter()
        with K._FirstUse(path, "the law 'x'") as use:
            waited = time.perf_counter() - t0
            assert use.elsewhere and not use.first  # built by the other: loaded, not compiled
    finally:
        holder.wait(timeout=60)
    assert holder.returncode == 0
    assert waited > 0.5, "the second process did not wait for the first's compile"
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "maglev-ftc: waiting for another process compiling the law 'x', first use ..."
    assert err[-1].startswith("maglev-ftc: the law 'x' was compiled by another process; waited ")


def test_the_observer_is_a_unit_of_the_core_reached_by_its_address():
    """The core's observer (maglev/observer_entry.py) compiles apart from the run driver and is
    keyed with the core; a kernel's fns carry its address once read, and a run observes
    through it (the metrics of a run are the observer's: a zero address would crash it)."""
    import numpy as np

    from maglev import abi as A
    from maglev.experiments import experiment
    from maglev.simulate import kernel, simulate

    assert "observer_entry.py" in K._CORE_SOURCES
    assert K._observer_path().name == f"maglev_observer_{K.core_key()}.py"
    k = kernel(experiment(1, 2))
    assert k.fns[A.F_OBSERVE] == K.observer_unit().observe.address != 0
    r = simulate(experiment(1, 2), record=False)
    assert r.status == "ok" and np.isfinite(r.flat["peak_error_pct_after_fault_1"])


def test_a_run_refuses_a_record_buffer_it_would_misread(tmp_path):
    """The observer reads the recorded signals by their data address, in C order: a strided view
    is refused, not written through as if it were contiguous."""
    import numpy as np
    import pytest

    from maglev.experiments import experiment
    from maglev.simulate import kernel, metric_names, pack, signal_names

    sc = experiment(1, 2)
    pk, k = pack(sc), kernel(sc)
    rec = np.zeros((10, 2 * len(signal_names(pk.law))))[:, ::2]
    with pytest.raises(ValueError, match="C-contiguous"):
        k.run(pk.P, pk.L, rec, np.zeros((1, len(metric_names(pk.law)))), 0, 1)


def test_the_process_beside_a_first_compile_builds_this_processes_observer(tmp_path, monkeypatch):
    """The second process a first compile of the driver starts (kernelgen._observer_beside)
    runs this interpreter on this package and this cache, so the observer it builds is the one
    this process will load: here it only writes the observer's marker where this process
    looks for it (the real build is what every cold compile runs). Where the observer is built
    already, no process is started."""
    import sys

    monkeypatch.setattr(K, "cache_root", lambda: tmp_path)
    monkeypatch.setattr(K, "_LOADED", {})
    monkeypatch.setattr(K, "_OBSERVER_BUILD", "import maglev.kernelgen as k; k._observer_path().with_suffix('.built')"
                                              ".write_text(k.__file__)")
    (tmp_path / "kernels").mkdir()
    monkeypatch.chdir(tmp_path)  # not where the package is found from
    monkeypatch.delenv("PYTHONPATH", raising=False)  # nor from this process's own path
    proc = K._observer_beside()
    assert proc is not None and proc.wait(timeout=120) == 0
    marker = K._observer_path().with_suffix(".built")
    assert marker.read_text() == K.__file__ and marker.parent == tmp_path / "kernels"
    assert K._observer_beside() is None  # built: nothing to do beside
    marker.unlink()
    monkeypatch.setattr(sys, "executable", None)  # an embedded interpreter: no process to start
    assert K._observer_beside() is None
    monkeypatch.undo()
    monkeypatch.setattr(K, "cache_root", lambda: tmp_path)
    monkeypatch.setattr(K, "_LOADED", {})
    monkeypatch.setitem(sys.modules, "fcntl", None)  # no compile locks to share the work by
    assert K._observer_beside() is None

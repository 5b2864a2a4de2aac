"""The compiled kernel and its units, built once and cached: a new law compiles only itself.

Three kinds of compiled module, each cached by numba (``cache=True``) in a file of its own:

* **the core** (:mod:`maglev.kernel_entry`: integrator, events, monitors, run driver; and its
  observer, :mod:`maglev.observer_entry`, a module of its own), one per installation, for every
  plant and every law;
* **a law's unit** (:mod:`maglev.unit_law`), one per law: its control and certificate as C
  callbacks (:mod:`maglev.abi`);
* **a plant's unit** (:mod:`maglev.unit_plant`), one per plant model.

The kernel calls its units through their addresses, so nothing of a law is compiled into it:
a law's first use, and its first use after an edit, compile its unit alone.

numba invalidates a cached function only when *its own* file changes, not when a function it
calls changes in another file. Each module is therefore written into the cache under a name that
carries a hash of every source compiled into it and of the Python and numba versions (the core:
its modules; a unit: its template, the calling convention, the law's or plant's module and the
code objects of its compiled functions, and its record's layout): change any of them and a new
module is written and compiled; nothing stale is ever loaded, and a kernel cached by one
installation is never reused by another of a different version. The core's sources are hashed
as this process imported them (read once, when this module is imported): reading them later
from disk let a process that had imported one version write a kernel under the key of a version
edited on disk since. Where the modules live: ``$MAGLEV_FTC_CACHE_DIR`` if set, else
``~/.cache/maglev-ftc`` (``$XDG_CACHE_HOME``), else a per-user temporary directory.

The first use of each module in an installation is said in one line on stderr (``compiling
...``), with how long it took: compiling the core takes about a minute, a unit seconds
(``maglev-ftc bench`` measures both). The core's observer is reached through an address, like a
unit, so that its compile need not wait for the run driver's: when a process compiles the
driver's ``run`` first in an installation, a second process compiles the observer beside it
(:func:`_observer_beside`), and the first loads it from the cache once it needs its address.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import inspect
import os
import platform
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from types import ModuleType

import numba
import numpy as np

from . import abi as A
from . import integrate as _integrate  # the core is imported before it is hashed
from . import loop as _loop  # noqa: F401
from . import field as _field
from . import layout as L
from . import lazy_emission, progress
from .registry import law_record_dtype

__all__ = ["kernel_for", "cache_root", "source_key", "Kernel", "core_module", "observer_unit", "law_unit", "plant_unit"]

_HERE = Path(__file__).resolve().parent
#: The core's modules compiled into the kernel (the core's key hashes them).
_CORE_SOURCES = ("abi.py", "integrate.py", "signals.py", "layout.py", "field.py", "events.py", "recorder.py",
                 "monitoring.py", "observer.py", "loop.py", "kernel_entry.py", "observer_entry.py")
#: The core's sources as this process imported them (see the module docstring).
_CORE_BYTES = tuple((_HERE / name).read_bytes() for name in _CORE_SOURCES)
#: How the core is built beyond numba's config: whether its machine code is emitted lazily, and
#: the code that does it (part of the core's key).
_HOW_BUILT = f"lazy emission {lazy_emission.available()}".encode() + (_HERE / "lazy_emission.py").read_bytes()
_UNIT_LAW = (_HERE / "unit_law.py").read_text()
_UNIT_PLANT = (_HERE / "unit_plant.py").read_text()
_MODULE_BYTES: dict[str, bytes] = {}
_BINDING = re.compile(r"^# -- binding.*?^# -- end of binding[^\n]*\n", re.S | re.M)

_LOCK = threading.RLock()
_LOADED: dict[tuple, object] = {}

#: numba's code-generation settings (``numba.core.config``) the core is compiled with, whatever
#: the environment says: part of the core's key, so that a core built otherwise is never loaded.
#: LLVM's loop vectorizer is off: the core's loops run over the state (n <= NMAX, unknown at
#: compile time), and the vectorizer gave each a vector body, a scalar remainder and the checks
#: between, in every module the loop is linked into. Without it a cold compile of the core took
#: 12 % less in each of three interleaved pairs, the runs were as fast and their metrics
#: bit-identical (docs/core.md, "Compile once", has the figures).
CORE_CODEGEN = {"LOOP_VECTORIZE": 0}


class _CoreCodegen:
    """numba's config set to :data:`CORE_CODEGEN`, and the machine code of the libraries numba
    finalizes meanwhile deferred to where it is executed (:mod:`maglev.lazy_emission`), while a
    core entry point is first called in this process (where numba compiles it, or loads it from
    the cache); restored after. Reentrant across threads: the settings are restored when the
    last such call returns."""

    def __init__(self):
        self._lock = threading.Lock()
        self._depth = 0
        self._saved: dict[str, object] = {}

    def __enter__(self):
        from numba.core import config

        with self._lock:
            if self._depth == 0:
                self._saved = {k: getattr(config, k) for k in CORE_CODEGEN}
                for k, v in CORE_CODEGEN.items():
                    setattr(config, k, v)
            self._depth += 1
        lazy_emission.deferring.__enter__()
        return self

    def __exit__(self, *exc):
        from numba.core import config

        lazy_emission.deferring.__exit__(*exc)
        with self._lock:
            self._depth -= 1
            if self._depth == 0:
                for k, v in self._saved.items():
                    setattr(config, k, v)
        return False


_core_codegen = _CoreCodegen()


def cache_root() -> Path:
    """Where the compiled modules live (see the module docstring)."""
    env = os.environ.get("MAGLEV_FTC_CACHE_DIR")
    candidates = []
    if env:
        candidates.append(Path(env))
    xdg = os.environ.get("XDG_CACHE_HOME")
    candidates.append(Path(xdg) / "maglev-ftc" if xdg else Path.home() / ".cache" / "maglev-ftc")
    candidates.append(Path(tempfile.gettempdir()) / f"maglev-ftc-{os.getuid() if hasattr(os, 'getuid') else 'user'}")
    for root in candidates:
        try:
            (root / "kernels").mkdir(parents=True, exist_ok=True)
            probe = root / "kernels" / f".probe-{os.getpid()}"
            probe.write_text("")
            probe.unlink()
            return root
        except OSError:
            continue
    raise OSError("no writable directory for the compiled kernels: set MAGLEV_FTC_CACHE_DIR")


def _module_source(fn) -> bytes:
    """The source of fn's module as first seen by this process, fn's own compiled code object
    (which is what numba compiles, whatever the file says now) and its compile options (bounds
    checking, the error model: :data:`maglev.registry.law_function`)."""
    name = fn.py_func.__module__
    if name not in _MODULE_BYTES:
        mod = sys.modules[name]
        try:
            _MODULE_BYTES[name] = Path(inspect.getfile(mod)).read_bytes()
        except (OSError, TypeError):
            _MODULE_BYTES[name] = inspect.getsource(fn.py_func).encode()
    options = repr(sorted((k, repr(v)) for k, v in getattr(fn, "targetoptions", {}).items())).encode()
    return _MODULE_BYTES[name] + _code_bytes(fn.py_func.__code__) + options


def _code_bytes(code) -> bytes:
    """A code object's bytecode, names and constants, nested code included (deterministic,
    unlike marshal, whose output depends on reference counts)."""
    parts = [code.co_code, repr(code.co_names).encode(), repr(code.co_varnames).encode()]
    for c in code.co_consts:
        parts.append(_code_bytes(c) if hasattr(c, "co_code") else repr(c).encode())
    return b"\0".join(parts)


def _versions() -> bytes:
    return f"{platform.python_version()} numba {numba.__version__} numpy {np.__version__}".encode()


def _key(*parts: bytes) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part)
        h.update(b"\0\0")
    h.update(_versions())
    return h.hexdigest()[:16]


def core_key() -> str:
    """Hash of everything compiled into the core, and of how it is compiled."""
    return _key(*_CORE_BYTES, repr(sorted(CORE_CODEGEN.items())).encode(), _HOW_BUILT)


def _law_binding(law) -> tuple[str, str]:
    """The law unit's binding block, and the key of its unit."""
    ctrl = law.control.py_func
    lines = ["# -- binding: the law {!r} ({}) ------".format(law.name, law.origin),
             f"from {ctrl.__module__} import {ctrl.__name__} as law_control  # noqa: E402"]
    parts = [_UNIT_LAW.encode(), _CORE_BYTES[0], _module_source(law.control)]
    if law.lyapunov is not None:
        lyap = law.lyapunov.py_func
        lines.append(f"from {lyap.__module__} import {lyap.__name__} as law_lyapunov  # noqa: E402")
        parts.append(_module_source(law.lyapunov))
    else:
        lines.append("from maglev.abi import no_lyapunov as law_lyapunov  # noqa: E402")
    record = law_record_dtype(law).descr
    lines.append(f"RECORD = {record!r}")
    lines.append("# -- end of binding")
    text = "\n".join(lines) + "\n"
    parts.append(text.encode())  # the module names too: one file per binding, never rewritten
    return text, _key(*parts)


def _plant_binding(plant) -> tuple[str, str]:
    deriv, init = plant.deriv.py_func, plant.initialize.py_func
    lines = [f"# -- binding: the plant {plant.name!r} ------",
             f"from {deriv.__module__} import {deriv.__name__} as plant_deriv  # noqa: E402",
             f"from {init.__module__} import {init.__name__} as plant_initialize  # noqa: E402",
             "# -- end of binding"]
    text = "\n".join(lines) + "\n"
    parts = [_UNIT_PLANT.encode(), _CORE_BYTES[0], _module_source(plant.deriv), _module_source(plant.initialize),
             repr(L.PARAM_DTYPE.descr).encode(), text.encode()]
    return text, _key(*parts)


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() else "_" for ch in text)[:40]


def _write(path: Path, text: str) -> None:
    """``text`` into ``path`` atomically, unless it is there already."""
    try:
        if path.read_text() == text:
            return
    except OSError:
        pass
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def _import(name: str, path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return mod


class _FirstUse:
    """Says on stderr that a module is being compiled for the first time in this installation
    (a marker file beside it records that it was built), and how long that took. The line comes
    once the compile has taken NOTICE_AFTER_S (a unit compiles in about that: a person waiting
    longer is told why; a compile that fails at once leaves only its error).

    A first compile also holds an exclusive lock on a file beside the module (``flock``, released
    by the kernel if the process dies), so that processes of one installation starting together
    (a report's second worker, a study's pool) compile each module once: the others wait, then
    load what it cached. Measured on an idle 2-core machine: two processes compiling the core's
    ``run`` side by side took 75 s each, where one takes 46 s."""

    NOTICE_AFTER_S = 2.0

    def __init__(self, path: Path, what: str):
        self.marker = path.with_suffix(".built")
        self.lockfile = path.with_suffix(".lock")
        self.what = what
        self.first = not self.marker.exists()
        self.elsewhere = False  # another process compiled it while this one waited
        self.t0 = 0.0
        self.said = threading.Event()
        self.timer: threading.Timer | None = None
        self.lock = None
        self.waiting = False  # another process holds the lock

    def _say(self) -> None:
        self.said.set()
        if self.waiting:
            progress.notice(f"maglev-ftc: waiting for another process compiling {self.what}, first use ...")
        else:
            progress.notice(f"maglev-ftc: compiling {self.what}, first use ...")

    def __enter__(self):
        self.t0 = time.perf_counter()
        if self.first:
            self.lock, self.waiting = _exclusive(self.lockfile)
            self.timer = threading.Timer(self.NOTICE_AFTER_S, self._say)
            self.timer.daemon = True
            self.timer.start()
            if self.waiting:
                try:
                    _wait_for(self.lock)
                except BaseException:  # interrupted while waiting: __exit__ will not run
                    self.timer.cancel()
                    raise
            if self.marker.exists():
                self.first, self.elsewhere = False, True
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            if self.timer is not None:
                self.timer.cancel()
            dt = time.perf_counter() - self.t0
            if self.first and exc_type is None:
                if self.said.is_set():
                    progress.notice(f"maglev-ftc: compiled {self.what} in {dt:.1f} s (cached for later runs)")
                try:
                    _write(self.marker, f"{dt:.3f}\n")
                except OSError:
                    pass
            elif self.elsewhere and self.said.is_set():
                progress.notice(f"maglev-ftc: {self.what} was compiled by another process; waited {dt:.1f} s")
        finally:
            if self.lock is not None:
                self.lock.close()  # releases the flock
        return False


def _exclusive(path: Path):
    """(an open file for an exclusive ``flock`` on ``path``, whether another process holds it):
    held already when not (:func:`_wait_for` takes it once it is free). (None, False) where there
    is no such lock (no fcntl, a file system that refuses it): then each process compiles for
    itself, as numba's cache allows."""
    try:
        import fcntl
    except ImportError:
        return None, False
    try:
        fh = open(path, "a")
    except OSError:
        return None, False
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return fh, True
    except OSError:
        fh.close()
        return None, False
    return fh, False


def _wait_for(fh) -> None:
    """Block until the lock of :func:`_exclusive` is this process's (an interruption meanwhile
    closes the file and propagates)."""
    import fcntl

    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
    except BaseException:
        fh.close()
        raise


def _folder() -> Path:
    return cache_root() / "kernels"


def core_module() -> ModuleType:
    """The core's entry points (:mod:`maglev.kernel_entry` as compiled in the cache)."""
    with _LOCK:
        mod = _LOADED.get("core")
        if mod is None:
            key = core_key()
            name = f"maglev_core_{key}"
            path = _folder() / f"{name}.py"
            _write(path, f"# Generated by maglev.kernelgen from maglev/kernel_entry.py (key {key}); do not edit.\n"
                   + _CORE_BYTES[_CORE_SOURCES.index("kernel_entry.py")].decode())
            mod = _LOADED["core"] = _import(name, path)
            mod.__first_use__ = {}
        return mod


_OBSERVER_PREFIX = "maglev_observer"


def _observer_path() -> Path:
    """Where :func:`observer_unit` writes the observer's module (its marker and lock beside it)."""
    return _folder() / f"{_OBSERVER_PREFIX}_{core_key()}.py"


def observer_unit() -> ModuleType:
    """The core's observer (:mod:`maglev.observer_entry` as compiled in the cache, keyed with
    the core and compiled with its settings)."""
    key = core_key()
    source = (f"# Generated by maglev.kernelgen from maglev/observer_entry.py (key {key}); do not edit.\n"
              + _CORE_BYTES[_CORE_SOURCES.index("observer_entry.py")].decode())
    return _unit("observer", "", key, source, _OBSERVER_PREFIX, "the kernel's observer (once per installation)",
                 codegen=_core_codegen)


#: How the process beside a first compile of the driver builds the observer.
_OBSERVER_BUILD = "import maglev.kernelgen as k; k.observer_unit()"


def _observer_beside() -> subprocess.Popen | None:
    """Where this installation has built neither the observer nor the driver's entry about to
    be compiled here: a second process that compiles the observer meanwhile (it takes the
    observer's compile lock; :func:`observer_unit` here then waits for it and loads what it
    cached). None where the observer is built or loaded already, where there are no compile locks
    to share the work by (no ``fcntl``), or where no process can be started (no known interpreter
    executable, or the start fails): then this process compiles the observer itself, after the
    driver. The second process is this interpreter with this package first on its path and this
    cache; it writes nothing but the cache, and if it dies the lock is released and this process
    compiles the observer itself."""
    try:
        import fcntl  # noqa: F401 - only to know whether the compile lock can be shared
    except ImportError:
        return None
    if not sys.executable:  # an embedded interpreter: nothing to start
        return None
    if "observer" in _LOADED or _observer_path().with_suffix(".built").exists():
        return None
    env = {**os.environ, "MAGLEV_FTC_CACHE_DIR": str(cache_root())}
    env["PYTHONPATH"] = os.pathsep.join([str(_HERE.parent), *filter(None, [env.get("PYTHONPATH")])])
    try:
        return subprocess.Popen([sys.executable, "-c", _OBSERVER_BUILD], env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, close_fds=True)
    except (OSError, ValueError):
        return None


def _reap(proc: subprocess.Popen | None) -> None:
    """Collect the exit of the process of :func:`_observer_beside` (it exits once the observer
    it built is cached, which the caller has waited for; a process still running is left to
    finish on its own)."""
    if proc is not None:
        try:
            proc.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            pass


def _unit(cache_key, binding: str, key: str, template: str, prefix: str, what: str,
          codegen=contextlib.nullcontext()) -> ModuleType:
    """A unit's module: its template with ``binding`` for its binding block (if it has one),
    written into the cache under ``prefix`` and ``key``, compiled at its first import (inside
    ``codegen``: the core's settings for the core's observer), then loaded from the cache."""
    with _LOCK:
        mod = _LOADED.get(cache_key)
        if mod is None:
            name = f"{prefix}_{key}"
            path = _folder() / f"{name}.py"
            _write(path, _BINDING.sub(lambda m: binding, template, count=1))
            with _FirstUse(path, what), codegen:
                mod = _import(name, path)
            _LOADED[cache_key] = mod
        return mod


def law_unit(law) -> ModuleType:
    """The compiled unit of ``law``."""
    binding, key = _law_binding(law)
    return _unit(("law", law.name, law.origin, id(law.control), key), binding, key, _UNIT_LAW,
                 f"maglev_law_{_slug(law.name)}", f"the law {law.name!r}")


def plant_unit(plant) -> ModuleType:
    """The compiled unit of ``plant``."""
    binding, key = _plant_binding(plant)
    return _unit(("plant", plant.name, id(plant.deriv), key), binding, key, _UNIT_PLANT,
                 f"maglev_plant_{_slug(plant.name)}", f"the plant model {plant.name!r}")


def source_key(plant, law) -> str:
    """Hash of everything a run of (plant, law) executes: the core and both units."""
    return _key(core_key().encode(), _law_binding(law)[1].encode(), _plant_binding(plant)[1].encode())


def _as_bytes(records: np.ndarray) -> np.ndarray:
    """A law's records as the kernel takes them: one row of bytes per trajectory (records given
    as bytes already pass as they are)."""
    if records.dtype == np.uint8 and records.ndim == 2 and records.flags.c_contiguous:
        return records
    rec = np.ascontiguousarray(records)
    return rec.view(np.uint8).reshape(len(rec), rec.dtype.itemsize)


class Kernel:
    """The compiled kernel bound to one (plant, law): the core's entry points with the units'
    addresses. Methods take the packed records (:func:`maglev.simulate.pack`)."""

    def __init__(self, plant, law):
        self.plant, self.law = plant, law
        self._core = core_module()
        self._law_unit = law_unit(law)
        self._plant_unit = plant_unit(plant)
        self._fns = np.zeros(A.N_FNS, dtype=np.int64)
        self._fns[A.F_CONTROL] = self._law_unit.control.address
        self._fns[A.F_LYAPUNOV] = self._law_unit.lyapunov.address
        self._fns[A.F_DERIV] = self._plant_unit.deriv.address
        self._fns[A.F_INITIALIZE] = self._plant_unit.initialize.address
        self._observer_ready = False  # the observer's address: read at the first run (see fns)

    @property
    def fns(self) -> np.ndarray:
        """The entry points the core calls (``maglev.abi.F_*``), the observer's included: its
        first read in a process loads the observer (or compiles it, once per installation)."""
        return self._with_observer()

    def _with_observer(self) -> np.ndarray:
        if not self._observer_ready:
            self._fns[A.F_OBSERVE] = observer_unit().observe.address
            self._observer_ready = True
        return self._fns

    @property
    def core(self) -> ModuleType:
        """The core's compiled entry points, for compiled callers (they take ``fns`` last and the
        law's records as bytes: :meth:`law_bytes`)."""
        return self._core

    #: The closed loop's vector field ``rhs(t, y, dy, c)`` with ``c = (P[i], law_bytes(L)[i], w,
    #: ms, rec, fns)``: what every solver of the bench integrates.
    rhs = _field.closed_loop_rhs

    @staticmethod
    def law_bytes(records: np.ndarray) -> np.ndarray:
        """A law's records as the core takes them."""
        return _as_bytes(records)

    def _entry(self, name: str):
        """A core entry point; its first call in an installation is said on stderr."""
        fn = getattr(self._core, name)
        seen = self._core.__first_use__
        if name in seen:
            return fn, None
        seen[name] = True
        return fn, _FirstUse(Path(self._core.__file__).with_name(f"{Path(self._core.__file__).stem}.{name}.py"),
                             f"the kernel's {name} (once per installation)")

    #: The core's entry points that call the observer: its address is in ``fns`` before they run.
    _OBSERVING = frozenset(("run", "run_bdf"))

    def _call(self, name: str, *args):
        fn, first = self._entry(name)
        if first is None:
            if not self._observer_ready and name in self._OBSERVING:
                self._with_observer()
            return fn(*args)
        with first, _core_codegen:
            if name in self._OBSERVING:
                # the driver compiled here and, where neither is built yet, the observer in a
                # second process meanwhile; then its address read (waiting for that process)
                beside = _observer_beside() if first.first else None
                fn.compile(tuple(numba.typeof(a) for a in args))
                self._with_observer()
                _reap(beside)
            return fn(*args)

    def compiled(self, name: str, *args):
        """Core entry point ``name`` itself, compiled (or loaded) for arguments like ``args``, for
        a caller that calls it many times and can afford no wrapper per call (the oracle); its
        first use is said and compiled as :meth:`_call`'s. ``args`` are typed, not called."""
        fn, first = self._entry(name)
        if first is not None:
            with first, _core_codegen:
                fn.compile(tuple(numba.typeof(a) for a in args))
        return fn

    def run(self, P, Lr, rec, M, first, last, F=None):
        """Trajectories first..last-1 (see :func:`maglev.kernel_entry.run`); a failed law's
        inputs into F (n, N_FAIL) if given."""
        if F is None:
            F = np.zeros((len(P), L.N_FAIL))
        if isinstance(rec, np.ndarray) and not rec.flags.c_contiguous:  # the observer reads it in C order
            raise ValueError("Kernel.run: rec must be a C-contiguous array")
        # BDF has the largest method code: a batch with any bdf record takes the driver with BDF
        entry = "run_bdf" if P["method"][first:last].max(initial=0) == _integrate.METHOD_BDF else "run"
        return self._call(entry, P, _as_bytes(Lr), rec, M, F, first, last, self._fns)

    @staticmethod
    def integration_only(P: np.ndarray) -> np.ndarray:
        """A copy of the first record with ``integration_only`` set: :meth:`run` integrates it
        with nothing observed (status and the solver's counts valid, the metrics not). Made once
        and reused by a caller that times it (the copy of a record costs ~30 us, a fifth of a
        short run)."""
        P1 = P[:1].copy()
        P1["integration_only"] = 1
        return P1

    def prepare(self, P, Lr, w, ms, y):
        return self._call("prepare", P, _as_bytes(Lr), w, ms, y, self._fns)

    def segment_at(self, P, Lr, w, ms, t, y):
        return self._call("segment_at", P, _as_bytes(Lr), w, ms, t, y, self._fns)

    def rhs_w(self, P, Lr, w, ms, t, y, dy):
        return self._call("rhs_w", P, _as_bytes(Lr), w, ms, t, y, dy, self._fns)

    def lyapunov_at(self, P, Lr, w, t, y):
        return self._call("lyapunov_at", P, _as_bytes(Lr), w, t, y, self._fns)

    def plant_at(self, P, Lr, w, t, tseg, y, i1, i2, dy):
        return self._call("plant_at", P, _as_bytes(Lr), w, t, tseg, y, i1, i2, dy, self._fns)

    def next_breakpoint(self, P, t):
        return self._call("next_breakpoint", P, t)

    def track_at(self, P, w, t):
        return self._call("track_at", P, w, t)


def kernel_for(plant, law) -> Kernel:
    """The kernel of (plant, law): the core, compiled once, bound to the two units."""
    key = (plant.name, id(plant.deriv), law.name, law.origin, id(law.control))
    with _LOCK:
        k = _LOADED.get(key)
        if k is None:
            k = _LOADED[key] = Kernel(plant, law)
        return k

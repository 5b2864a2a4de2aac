"""How a user's law module is admitted and imported: data never names code, and a law's file
is imported under a name of its own.

A law spec (``path/to/file.py:NAME`` or ``package.module:NAME``) is code: importing it runs it.
So the rule is:

* **Code may name a spec; data may not, unless the user vouches for it.** A Python caller
  (``Scenario(controller=spec)``, the testing API, a test) and the user's own ``--controller``
  flag are code. A counterexample record (``simulate --from``), a study spec, a ``--set`` list
  are data: inside :func:`reading_data` a spec is refused (:class:`ParameterError` naming
  ``controller``) unless :func:`trust` admitted it first, which ``--controller SPEC`` and
  ``--trust-law SPEC`` do. Built-in laws and installed entry points are not specs: data may
  name them.
* **A relative file path in data is resolved against the data file's folder** (the ``base``
  of :func:`reading_data`), never against the current directory; :func:`canonical` gives
  the absolute form the scenario then carries, so worker processes import the same file.

A file law is imported by :func:`import_file` under :func:`module_name` (a digest of its
absolute path plus its stem), never under its stem, and its folder is not put on
``sys.path``: ``laws/json.py`` is the user's ``json``, not the standard library's, and a stray
``json.py`` beside a law shadows nothing. The module is registered in ``sys.modules`` under
that name, so the generated kernel (``maglev.kernelgen``: ``import <law_module> as _lm``) and
pickle find it. Other processes (joblib workers, which unpickle a scenario's law parameters
before they build anything) find it through :class:`_LawFileFinder`, a ``sys.meta_path``
finder that maps the name back to the file through the environment variable
:data:`LAW_FILES_ENV` (inherited by every child process). The contract with the kernel
generator: ``law.control.py_func.__module__`` is an importable name in every process that has
imported :mod:`maglev.registry` with that environment.

While a law module is imported, ``os._exit`` and ``os.abort`` raise instead of ending the
process (a law that calls one is refused in one line, like one calling ``sys.exit``), and a module that
changes the working directory is refused, with the directory put back (a relative ``--out``
keeps meaning what the user typed).
"""

from __future__ import annotations

import _signal  # the handlers as the interpreter holds them (_handler)
import contextlib
import hashlib
import importlib.abc
import importlib.util
import os
import re
import signal
import sys
import threading
from pathlib import Path
from typing import Iterator

from .errors import ParameterError

__all__ = ["LAW_FILES_ENV", "MODULE_PREFIX", "canonical", "trust", "is_trusted", "reading_data", "admit",
           "import_file", "module_name", "is_spec", "guarded_import", "call_hook", "hooks_guarded"]

#: Environment variable listing (os.pathsep-separated) the law files this process imported,
#: for its child processes' :class:`_LawFileFinder`.
LAW_FILES_ENV = "MAGLEV_FTC_LAW_FILES"
#: Prefix of every file law's module name.
MODULE_PREFIX = "maglev_ftc_law_"

_TRUSTED: set[str] = set()
#: The data sources being read (innermost last): (what, folder relative paths resolve against).
_DATA: list[tuple[str, Path | None]] = []


def is_spec(name: str) -> bool:
    """A law spec (code to import), as opposed to a registered name or an entry point."""
    return ":" in name


def canonical(spec: str, base: str | os.PathLike | None = None) -> str:
    """``file.py:NAME`` with the file's absolute path (a relative one resolved against
    ``base``, else the current directory); ``package.module:NAME`` as it is."""
    target, sep, attr = spec.rpartition(":")
    if not sep or not target.endswith(".py"):
        return spec
    path = Path(target).expanduser()
    if not path.is_absolute():
        path = Path(base if base is not None else os.getcwd()) / path
    return f"{path.resolve()}:{attr}"


def trust(spec: str, base: str | os.PathLike | None = None) -> str:
    """Admit ``spec`` (the user named it on the command line, or in code): data that names the
    same law may then load it. Returns its canonical form."""
    key = canonical(spec, base)
    _TRUSTED.add(key)
    return key


def is_trusted(spec: str, base: str | os.PathLike | None = None) -> bool:
    return canonical(spec, base) in _TRUSTED


@contextlib.contextmanager
def reading_data(what: str, base: str | os.PathLike | None = None) -> Iterator[None]:
    """While data (``what``: ``--from FILE``, ``spec FILE``, ``--set``) is turned into
    scenarios, a law spec it names is refused unless trusted (see the module docstring)."""
    _DATA.append((what, Path(base) if base is not None else None))
    try:
        yield
    finally:
        _DATA.pop()


def admit(name: str) -> str:
    """``name`` as the registry should load it: unchanged outside :func:`reading_data`;
    inside, a spec must be trusted (else a one-line refusal), and a file spec comes back in
    its canonical form (resolved against the data's folder)."""
    if not _DATA or not is_spec(name):
        return name
    what, base = _DATA[-1]
    key = canonical(name, base)
    if key not in _TRUSTED:
        raise ParameterError("controller", f"{what} names the law {_short(name)!r}, which is code (a file or module "
                             "to import): data may name only a built-in law or an installed entry point; if you "
                             f"trust it, run it with --trust-law {_short(key)}")
    return key


def _short(text: str, limit: int = 200) -> str:
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def module_name(path: Path) -> str:
    """The module name of the law file at ``path`` (absolute): unique per file, the same in
    every process."""
    digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
    stem = re.sub(r"\W", "_", path.stem)[:40]
    return f"{MODULE_PREFIX}{digest}_{stem}"


def _listed_files() -> list[str]:
    return [p for p in os.environ.get(LAW_FILES_ENV, "").split(os.pathsep) if p]


def _remember(path: Path) -> None:
    files = _listed_files()
    if str(path) not in files:
        os.environ[LAW_FILES_ENV] = os.pathsep.join(files + [str(path)])


class _LawFileFinder(importlib.abc.MetaPathFinder):
    """Finds ``maglev_ftc_law_<digest>_<stem>`` among the files of :data:`LAW_FILES_ENV`."""

    def find_spec(self, fullname, path=None, target=None):
        if not fullname.startswith(MODULE_PREFIX):
            return None
        for text in _listed_files():
            file = Path(text)
            if module_name(file) == fullname and file.is_file():
                return importlib.util.spec_from_file_location(fullname, file)
        return None


if not any(isinstance(f, _LawFileFinder) for f in sys.meta_path):
    sys.meta_path.append(_LawFileFinder())


class _ExitCalled(BaseException):
    """Raised in place of ``os._exit(code)`` or ``os.abort()`` (``code`` None) while a law module is imported."""

    def __init__(self, code):
        super().__init__(code)
        self.code = code

    def __str__(self) -> str:
        return "called os.abort()" if self.code is None else f"called os._exit({self.code!r})"


class _ToStderr:
    """What a law module sees as ``sys.stdout`` while it runs in the guard: its prints go to stderr
    (stdout holds the command's output, a JSON document with ``--json``); closing it closes nothing."""

    def __init__(self, err):
        self._err = err

    def write(self, text):
        return self._err.write(text)

    def flush(self):
        self._err.flush()

    def close(self):
        pass

    closed = False

    def isatty(self):
        return False


def _handler(signum: int):
    """The handler of ``signum`` as the interpreter holds it. ``signal.getsignal`` returns the
    same value wrapped in an enum, at ~6 us a call against ~0.1 us: four of them were three
    quarters of a guard, which packing runs once per scenario of a law from outside."""
    return _signal.getsignal(signum)


#: The signals whose handlers a law must leave alone (the command's own stop on Ctrl-C and TERM).
_SIGNALS = tuple((name, getattr(signal, name)) for name in ("SIGINT", "SIGTERM") if hasattr(signal, name))


def _process_state() -> dict:
    """What a law module could change that the rest of the command relies on."""
    import builtins

    state = {"sys.stderr": sys.stderr, "builtins.print": builtins.print,
             "the recursion limit": sys.getrecursionlimit()}
    for name, signum in _SIGNALS:  # read in any thread (only setting one needs the main thread)
        state[f"the {name} handler"] = _handler(signum)
    return state


def _restore(state: dict) -> list[str]:
    """Put back what changed in ``state``; the names of what had changed."""
    import builtins

    changed = []
    for key, value in state.items():
        if key == "sys.stderr" and sys.stderr is not value:
            sys.stderr = value
        elif key == "builtins.print" and builtins.print is not value:
            builtins.print = value
        elif key == "the recursion limit" and sys.getrecursionlimit() != value:
            sys.setrecursionlimit(value)
        elif key.endswith("handler") and _handler(getattr(signal, key.split()[1])) != value:
            signal.signal(getattr(signal, key.split()[1]), value)
        else:
            continue
        changed.append(key)
    return changed


#: The guard swaps process-wide state (``sys.stdout``, ``os._exit``, ...) and puts it back: two
#: threads in it at once (simulate_batch packs its chunks in several) would each take the other's
#: swapped state for the real one, leave stdout on stderr and report the other's swap as the
#: law's. One thread at a time, then; re-entrant, since a guarded set-up calls guarded hooks.
_GUARD_LOCK = threading.RLock()
#: Per thread: the law whose Python functions this thread is running inside
#: :func:`hooks_guarded` (its hooks are then called without a guard of their own).
_ACTIVE = threading.local()


@contextlib.contextmanager
def guarded_import(what: str, doing: str = "its module", when: str = "while it was imported") -> Iterator[None]:
    """Run a law module's import (or, with ``doing``/``when``, another call of the law's Python
    code: :func:`call_hook`) so that it cannot end, move or rewire the process:

    * ``os._exit`` and ``os.abort`` raise (a one-line refusal);
    * a change of the working directory is undone and refused;
    * ``sys.stdout`` is stderr meanwhile (a print would corrupt the command's output), and a
      module that replaces ``sys.stdout``, ``sys.stderr`` or ``print``, sets the recursion limit
      or installs a SIGINT/SIGTERM handler (which would defeat the command's own) is refused,
      with all of it put back.

    What this does not catch: a signal the module sends itself (``os.kill(os.getpid(),
    signal.SIGABRT)``, ``signal.raise_signal``), a reference to the real function taken before the
    guard (by a module imported earlier), a thread it starts, or C code that aborts.

    One thread at a time (:data:`_GUARD_LOCK`)."""
    with _GUARD_LOCK:
        with _guarded(what, doing, when):
            yield


@contextlib.contextmanager
def _guarded(what: str, doing: str, when: str) -> Iterator[None]:
    """The guard of :func:`guarded_import`, without its lock."""
    try:
        cwd = os.getcwd()
    except OSError:
        cwd = None
    real_exit, real_abort = os._exit, os.abort

    def no_exit(code=0):
        raise _ExitCalled(code)

    def no_abort():
        raise _ExitCalled(None)

    # os.abort is posix.abort: patch both names a module may call it by
    real_posix = getattr(sys.modules.get("posix"), "abort", None)
    state = _process_state()
    real_stdout = sys.stdout
    law_stdout = _ToStderr(sys.stderr) if sys.stderr is not None else real_stdout
    os._exit, os.abort = no_exit, no_abort
    if real_posix is not None:
        sys.modules["posix"].abort = no_abort
    sys.stdout = law_stdout
    changed: list[str] = []
    try:
        yield
    except _ExitCalled as err:
        raise ParameterError("controller", f"law {_short(what)!r}: {doing} {err} {when} "
                             "(refused: a law must not end the process)") from None
    finally:
        os._exit, os.abort = real_exit, real_abort
        if real_posix is not None:
            sys.modules["posix"].abort = real_posix
        if sys.stdout is not law_stdout:
            changed.append("sys.stdout")
        sys.stdout = real_stdout
        changed += _restore(state)
        moved = None
        if cwd is not None:
            try:
                moved = os.getcwd() if os.getcwd() != cwd else None
            except OSError:
                moved = "(a deleted directory)"
            if moved is not None:
                os.chdir(cwd)
    if moved is not None:
        raise ParameterError("controller", f"law {_short(what)!r}: {doing} changed the working directory to "
                             f"{moved} {when} (refused, and the directory put back)")
    if changed:
        raise ParameterError("controller", f"law {_short(what)!r}: {doing} changed {', '.join(changed)} {when} "
                             "(refused, and put back: the command relies on them)")


def call_hook(law, hook: str, *args, use=None):
    """``law.<hook>(*args)`` for one of a law's Python functions (``derived``, ``rate``,
    ``initial_states``), which run outside the compiled kernel, before each run, and ``use``
    (the caller's use of the value: a wrong shape, a missing field) on what it returns: for a
    law that is not built in, a raise, ``sys.exit``, ``os._exit``, ``os.abort`` or a change of directory
    there is a one-line :class:`ParameterError` naming the law and the function (a raise was a
    traceback, ``os._exit(0)`` a silent exit 0). A built-in law's hook is called as it is: its
    failure is a bug of the suite, and its traceback says where."""
    fn = getattr(law, hook)
    if law.origin == "built-in":
        return fn(*args) if use is None else use(fn(*args))
    doing = f"its {hook}()"
    try:
        if getattr(_ACTIVE, "law", None) is law:  # inside hooks_guarded: guarded already
            _ACTIVE.doing = doing  # what the enclosing guard names, should this call end or change the process
            value = fn(*args)
        else:
            with guarded_import(law.name, doing, "while the run was set up"):
                value = fn(*args)
    except ParameterError:
        raise
    except (Exception, SystemExit) as err:  # noqa: BLE001 - whatever the user's function raises is its failure
        message = _short(str(err), 200)
        raise ParameterError("controller", f"law {_short(law.name)!r}: {doing} raised {type(err).__name__}"
                             f"{': ' + message if message else ''}") from None
    if use is None:
        return value
    try:   # what the caller makes of the value: a wrong shape or a missing field is the law's too
        return use(value)
    except (TypeError, ValueError, KeyError, IndexError) as err:
        raise ParameterError("controller", f"law {_short(law.name)!r}: {doing} returned {_short(repr(value), 80)}, "
                             f"which cannot be used ({type(err).__name__}: {_short(str(err), 120)})") from None


@contextlib.contextmanager
def hooks_guarded(law) -> Iterator[None]:
    """One guard (:func:`guarded_import`) around all of a scenario's calls of ``law``'s Python
    functions (:func:`call_hook`), instead of one each: packing a scenario calls two or three,
    and a guard costs time (two signal handlers read and compared, the working directory,
    stdout swapped: 14 us by timeit, 32 us before the handlers were read raw, :func:`_handler`),
    which made a batch of a law from outside 15 % slower than the same law built in (the bench's
    external-law row, 0.854). Each refusal still names the hook: a raise or
    ``os._exit`` the one that did it, a change of the process (the directory, stdout, a handler),
    found when the guard ends, the last one called. Built-in laws are called as they are."""
    if law.origin == "built-in" or getattr(_ACTIVE, "law", None) is law:
        yield
        return
    _ACTIVE.doing = "its Python functions"
    with guarded_import(law.name, _LastHook(), "while the run was set up"):
        _ACTIVE.law = law
        try:
            yield
        finally:
            _ACTIVE.law = None


class _LastHook:
    """The ``doing`` of :func:`hooks_guarded`'s guard: the hook this thread called last, named
    when the guard finds the process changed at its end."""

    def __str__(self) -> str:
        return getattr(_ACTIVE, "doing", "its Python functions")

    def __format__(self, spec: str) -> str:  # f-strings format it
        return format(str(self), spec)


def import_file(path: Path, what: str):
    """Import the law file at ``path`` (absolute) under :func:`module_name` (once per process)."""
    name = module_name(path)
    module = sys.modules.get(name)
    if module is not None:
        return module
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ParameterError("controller", f"law {_short(what)!r}: {str(path)!r} cannot be imported as a module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        with guarded_import(what):
            spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    _remember(path)
    return module

"""Machine code for a compiled library only when an address in it is asked for.

numba compiles every function into a code library of its own and finalizes it as soon as the
function is compiled: it links the callees' modules in, optimizes the result and emits its
machine code (LLVM's back end), so as to hand out the function's address. A caller then links
the callee's optimized module into its own and the whole tree is optimized and emitted again, one
level up. The core's ``run`` sits on top of about 130 such libraries (the run driver, the
integrator, the observer and their callees, each a few levels deep), and each level emitted the
code of everything below it once more. None of that intermediate code is ever executed: the
core's functions are called only from compiled code (they have no CPython wrapper), and the
caller's module holds its own copy of each of them; what runs, and what the cache keeps, is the
entry point's object, the whole tree in one.

While :data:`deferring` is active (the kernel generator enters it around the first call of a core
entry point, :mod:`maglev.kernelgen`), a library that numba finalizes keeps its optimized module,
linkable exactly as before, but is not handed to the execution engine; its machine code is
emitted the first time an address of one of its own symbols is asked for (an entry point's
CPython wrapper, a ``cfunc``) or its object is serialized for the cache. Nothing else changes:
the modules the callers link are the ones numba optimized, and the optimization passes run as
they did. numba's back end used to rewrite a library's module in place as it emitted it (its
code-generation preparation passes), and a caller linked the rewritten module; now it links the
module as optimized, so an entry point's object is not byte-for-byte the one built before. Its
arithmetic is the same IEEE arithmetic (no fast-math flag is set anywhere in the core, so no pass
may reorder or contract it): metrics and recorded signals were bit-identical on every run
compared (docs/core.md, "Compile once", has the measurement with the times).

A library whose object came from the cache is never deferred (numba gives it its object before
finalizing it). The deferral is applied only to the numba release it was written against, once
the attributes it relies on are found; elsewhere :func:`available` is False, every library is
finalized as numba does it, and the kernel's key says which of the two built a core.
"""

from __future__ import annotations

import threading
import weakref

import numba

__all__ = ["available", "deferring", "TESTED_NUMBA"]

#: The numba releases (major, minor) whose code-library internals this module was written
#: against and tested with; any other release finalizes every library as numba does.
TESTED_NUMBA = ((0, 68),)

_active = 0
_active_lock = threading.Lock()


def _numba_release() -> tuple[int, int]:
    parts = numba.__version__.split(".")
    try:
        return int(parts[0]), int(parts[1])
    except (IndexError, ValueError):
        return (0, 0)


def _internals():
    """numba's code-library classes, if they have what the deferral relies on (else None)."""
    try:
        from numba.core import codegen as cg
        from numba.core.compiler_lock import global_compiler_lock
    except ImportError:
        return None
    lib, gen = getattr(cg, "JITCodeLibrary", None), getattr(cg, "JITCPUCodegen", None)
    needed = ((lib, ("_finalize_final_module", "_finalize_specific", "get_pointer_to_function",
                     "_get_compiled_object")),
              (gen, ("_add_module", "set_env")))
    if any(cls is None or not all(hasattr(cls, a) for a in attrs) for cls, attrs in needed):
        return None
    return cg, global_compiler_lock


def available() -> bool:
    """Whether this numba release gets the deferral (:data:`TESTED_NUMBA` and its internals)."""
    return _numba_release() in TESTED_NUMBA and _internals() is not None


class _Deferring:
    """Active while entered, in any thread (a count: the last exit ends it)."""

    def __enter__(self):
        global _active
        if available():
            _install()
            with _active_lock:
                _active += 1
        return self

    def __exit__(self, *exc):
        global _active
        if available():
            with _active_lock:
                _active -= 1
        return False


#: Entered around the first call of a core entry point (:class:`maglev.kernelgen._CoreCodegen`).
deferring = _Deferring()

_installed = False
_install_lock = threading.Lock()


def _install() -> None:
    """Replace four methods of numba's JIT code library and codegen by ones that defer, once per
    process. Outside :data:`deferring` they do what numba's do (a library finalized meanwhile
    is emitted on demand whenever it is asked for, so it never outlives the deferral unusable)."""
    global _installed
    with _install_lock:
        if _installed:
            return
        cg, compiler_lock = _internals()
        lib_cls, gen_cls = cg.JITCodeLibrary, cg.JITCPUCodegen
        finalize_final = lib_cls._finalize_final_module
        pointer_to = lib_cls.get_pointer_to_function
        compiled_object = lib_cls._get_compiled_object
        set_env = gen_cls.set_env

        def emit(lib) -> None:
            """Hand a deferred library's module to the engine and emit its code (what numba's
            finalization skipped), and the environments set meanwhile."""
            with compiler_lock:
                if not lib.__dict__.pop("_maglev_deferred", False):
                    return
                cleanup = lib._codegen._add_module(lib._final_module)
                if cleanup:
                    weakref.finalize(lib, cleanup)
                lib._finalize_specific()
                waiting = lib._codegen.__dict__.get("_maglev_envs", {})
                engine = lib._codegen._engine
                for name in [n for n in waiting if engine.is_symbol_defined(n)]:
                    set_env(lib._codegen, name, waiting.pop(name))

        def _finalize_final_module(self):
            if _active == 0 or getattr(self, "_compiled_object", None) is not None:
                return finalize_final(self)  # not deferring, or an object from the cache
            # numba's own finalization, without adding the module to the engine and emitting it
            # (the compiler lock is held: numba's finalize requires it)
            codegen = self._codegen
            codegen._add_module = lambda module: None
            self._finalize_specific = lambda: None
            try:
                finalize_final(self)
            finally:
                del codegen._add_module
                del self._finalize_specific
            self._maglev_deferred = True

        def get_pointer_to_function(self, name):
            self._ensure_finalized()
            if self.__dict__.get("_maglev_deferred"):
                try:
                    fn = self._final_module.get_function(name)
                except NameError:
                    return 0  # not defined here: numba's answer for an undefined symbol
                if fn.is_declaration:
                    return 0
                emit(self)
            return pointer_to(self, name)

        def _get_compiled_object(self):
            emit(self)
            return compiled_object(self)

        def set_env_deferred(self, env_name, env):
            # numba sets a function's environment right after asking for its address; in a
            # library still deferred the global is not in the engine yet (numba's own would
            # write through a null address): it is set when the library is emitted
            if not self._engine.is_symbol_defined(env_name):
                self.__dict__.setdefault("_maglev_envs", {})[env_name] = env
                return
            return set_env(self, env_name, env)

        lib_cls._finalize_final_module = _finalize_final_module
        lib_cls.get_pointer_to_function = get_pointer_to_function
        lib_cls._get_compiled_object = _get_compiled_object
        gen_cls.set_env = set_env_deferred
        _installed = True

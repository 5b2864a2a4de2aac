"""The registry of control laws and plant models: how a law or a plant plugs into the kernel.

A **law** (:class:`Law`) is data plus compiled functions:

* a parameter section: a frozen, validated dataclass (:class:`maglev.sections.Section`) whose
  fields carry a unit and a meaning; its prefix (``SECTION``) names its ``--set`` parameters;
* ``control(t, meas, ref, lp, xs, dxs, out)``, compiled with :func:`law_function`:

  - ``meas`` = (x1, v1, x2, v2, gap1, gap2): each magnet's controlled variable (its position,
    or its gap with ``model.target = gap``) [m], its rate [m/s], and its measured gap [m];
  - ``ref`` = (x_d, dx_d/dt, d2x_d/dt2) [m, m/s, m/s^2];
  - ``lp``: the law's parameter record (its section's fields, the controller's nominal plant
    values ``nm1 nm2 nload nks nkap1 nkap2 ng``, the current limit ``i_max`` it may know, and
    whatever ``derived(sc)`` adds);
  - ``xs``: the law's states (per magnet, magnet 1's first), ``dxs``: their rates (write them);
  - ``out`` = (i_cmd1, i_cmd2 [A], then each diagnostic for magnet 1 and 2): write them. The
    actuator clips the commands to [0, limits.i_max];

* optionally ``lyapunov(t, meas, ref, lp, xs, truth) -> V`` with ``truth`` = (varpi_1, varpi_2,
  M1, M2), the true effectiveness and masses (a certificate the kernel records as ``V``);
* its states' names, tolerance classes and initial values, its diagnostics (which one, if any,
  is the feasibility margin: negative means the law has no value there), its fastest
  closed-loop rate (for the fixed-step RK4 only), the metrics it adds (each state's final value,
  each diagnostic's minimum), and tags the claims registry reads (``paper-law``, ``estimate``).

The built-in laws (the paper's adaptive law, eqs 19-21, and the passive baseline, eq 27) are
registered exactly as a user's law is. A user's package registers one through the entry point
group ``maglev_ftc.controllers`` (``name = "package.module:LAW"``), or a command names it as
``--controller package.module:NAME`` or ``--controller path/to/file.py:NAME``.

A **plant** (:class:`PlantModel`) is the same kind of record around ``deriv`` and ``initialize``
(:mod:`maglev.plants`).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import lawfiles
from . import plants as _plants
from .errors import ParameterError
# The law and plant contract lives in maglev.interface; its names are re-exported here.
from .interface import (CORE_SECTIONS, NDIAG_MAX, NLAW_STATES_MAX, NOMINAL_FIELDS, STATE_CLASSES, Law, PlantModel,
                        law_function)
from .laws import adaptive as _adaptive
from .laws import passive as _passive

__all__ = ["Law", "PlantModel", "law_function", "register_law", "register_plant", "get_law",
           "get_plant", "law_names", "plant_names", "law_sections", "NOMINAL_FIELDS",
           "law_record_dtype", "law_values", "ENTRY_POINT_GROUP", "STATE_CLASSES", "NDIAG_MAX",
           "NLAW_STATES_MAX"]

ENTRY_POINT_GROUP = "maglev_ftc.controllers"
_LAWS: dict[str, Law] = {}
_PLANTS: dict[str, PlantModel] = {}
_SPEC_CACHE: dict[str, Law] = {}
_BUILTINS_LOADED = False


def _load_builtins() -> None:
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    _BUILTINS_LOADED = True
    for law in (_adaptive.LAW, _passive.LAW):
        _register(law, law.name)
    for plant in _plants.PLANTS:
        _PLANTS[plant.name] = plant
    _discover_entry_points()


def _entry_points():
    from importlib import metadata

    try:
        return list(metadata.entry_points(group=ENTRY_POINT_GROUP))
    except Exception:  # noqa: BLE001 - a broken environment must not break the core
        return []


_ENTRY_POINTS: dict[str, Any] = {}


def _discover_entry_points() -> None:
    """Entry points are listed without importing them; each is loaded when first named."""
    for ep in _entry_points():
        if ep.name not in _LAWS:
            _ENTRY_POINTS[ep.name] = ep


def _validate(law: Law, key: str) -> None:
    def bad(msg):
        raise ParameterError("controller", f"law {key!r}: {msg}")

    if not isinstance(law, Law):
        bad(f"is a {type(law).__name__}, not a maglev.registry.Law")
    if not (dataclasses.is_dataclass(law.params) and isinstance(getattr(law.params, "SECTION", None), str)
            and law.params.SECTION):
        bad("its params must be a frozen dataclass section with a SECTION prefix (see maglev.sections)")
    if law.params.SECTION in CORE_SECTIONS or "." in law.params.SECTION:
        bad(f"its section prefix {law.params.SECTION!r} clashes with the core's parameters")
    for other in _LAWS.values():
        if other.params.SECTION == law.params.SECTION and other.name != law.name:
            bad(f"its section prefix {law.params.SECTION!r} is already used by law {other.name!r}")
    if not hasattr(law.control, "py_func"):
        bad("its control function is not compiled: decorate it with @maglev.registry.law_function")
    for fn in (law.control, law.lyapunov):
        if fn is None:
            continue
        mod = sys.modules.get(fn.py_func.__module__)
        if mod is None or getattr(mod, fn.py_func.__name__, None) is not fn:
            bad(f"its compiled function {fn.py_func.__name__!r} must be a module-level name of "
                f"{fn.py_func.__module__!r} (the kernel imports it from there)")
    if len(law.state_classes) != len(law.states) or any(c not in STATE_CLASSES for c in law.state_classes):
        bad(f"state_classes must name one of {'|'.join(STATE_CLASSES)} per state")
    if len(law.states) > NLAW_STATES_MAX or len(law.diagnostics) > NDIAG_MAX:
        bad(f"at most {NLAW_STATES_MAX} states and {NDIAG_MAX} diagnostics per magnet")
    if law.feasibility is not None and law.feasibility not in law.diagnostics:
        bad(f"feasibility {law.feasibility!r} is not one of its diagnostics")
    if law.states and law.initial_states is None:
        bad("a law with states needs initial_states(sc)")


def _register(law: Law, key: str) -> Law:
    _validate(law, key)
    _LAWS[key] = law
    return law


def is_builtin(law: Law) -> bool:
    """Whether ``law`` is one of the laws this package ships (the same object, under any name):
    a fresh process finds it by its name alone."""
    return law is _adaptive.LAW or law is _passive.LAW


def only_builtins_registered() -> bool:
    """Whether every law registered in this process is one this package ships: then a fresh
    process (a worker) knows the same laws and the same parameter sections (a scenario's dump
    lists every registered law's section), and writes the same scenarios."""
    _load_builtins()
    return all(is_builtin(law) for law in _LAWS.values())


def register_law(law: Law, name: str | None = None) -> Law:
    """Register ``law`` under ``name`` (default ``law.name``) for this process."""
    _load_builtins()
    return _register(law, name or law.name)


def register_plant(plant: PlantModel) -> PlantModel:
    _load_builtins()
    _PLANTS[plant.name] = plant
    return plant


def _load_spec(spec: str) -> Law:
    """``package.module:NAME`` or ``path/to/file.py:NAME`` -> the Law object it names (a file
    under a module name of its own, its folder not put on sys.path: see maglev.lawfiles)."""
    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise ParameterError("controller", f"unknown law {spec!r} (allowed: {'|'.join(law_names())} "
                             "or package.module:NAME)")
    try:
        if target.endswith(".py"):
            path = Path(target).expanduser().resolve()
            if not path.is_file():
                raise ParameterError("controller", f"law {spec!r}: no such file {str(path)!r}")
            module = lawfiles.import_file(path, spec)
        else:
            with lawfiles.guarded_import(spec):
                module = importlib.import_module(target)
    except ParameterError:
        raise
    except (Exception, SystemExit) as err:  # noqa: BLE001 - any import failure (a sys.exit too) is the user's module's
        raise ParameterError("controller", f"law {spec!r}: its module failed to import: "
                             f"{type(err).__name__}: {' '.join(str(err).split())}") from None
    law = getattr(module, attr, None)
    if law is None:
        raise ParameterError("controller", f"law {spec!r}: module {module.__name__!r} has no {attr!r}")
    if isinstance(law, Law):
        law = dataclasses.replace(law, origin=spec)
    _validate(law, spec)
    return law


def get_law(name: str) -> Law:
    """The law a Scenario's ``controller`` names (a registered name, an entry point, or a spec)."""
    _load_builtins()
    if ":" in name:
        key = lawfiles.admit(name)  # data may not name code (maglev.lawfiles); a file by its absolute path
        if key != name:
            return get_law(key)
    if name in _LAWS:
        return _LAWS[name]
    if name in _ENTRY_POINTS:
        ep = _ENTRY_POINTS[name]
        try:
            law = ep.load()
        except (Exception, SystemExit) as err:  # noqa: BLE001 - a sys.exit at import too
            raise ParameterError("controller", f"law {name!r} (entry point {ep.value}): its module "
                                 f"failed to import: {type(err).__name__}: {' '.join(str(err).split())}") from None
        if isinstance(law, Law):
            law = dataclasses.replace(law, origin=f"entry point {ep.value}")
        return _register(law, name)
    if ":" in name:
        if name not in _SPEC_CACHE:
            law = _load_spec(name)
            _validate(law, name)
            _SPEC_CACHE[name] = law
            _LAWS[name] = law
        return _SPEC_CACHE[name]
    raise ParameterError("controller", f"unknown law {name!r} (allowed: {'|'.join(law_names())} "
                         "or package.module:NAME)")


def get_plant(name: str) -> PlantModel:
    _load_builtins()
    if name not in _PLANTS:
        raise ParameterError("model.plant", f"must be one of {'|'.join(_PLANTS)}, got {name!r}")
    return _PLANTS[name]


def law_names() -> list[str]:
    _load_builtins()
    return list(dict.fromkeys(list(_LAWS) + list(_ENTRY_POINTS)))


def plant_names() -> list[str]:
    _load_builtins()
    return list(_PLANTS)


_SECTIONS_CACHE: dict[str, type] = {}


def law_sections() -> dict[str, type]:
    """Parameter sections of every law registered so far, by prefix."""
    _load_builtins()
    if len(_SECTIONS_CACHE) != len({id(law) for law in _LAWS.values()}) or not _SECTIONS_CACHE:
        _SECTIONS_CACHE.clear()
        _SECTIONS_CACHE.update({law.params.SECTION: law.params for law in _LAWS.values()})
    return _SECTIONS_CACHE


# ---------------------------------------------------------------------------------------------
# The law's parameter record
# ---------------------------------------------------------------------------------------------


def _field_codes(cls) -> list[tuple[str, Any]]:
    out = []
    for f in dataclasses.fields(cls):
        check = f.metadata.get("check", ())
        kind = check[0] if check else "float"
        out.append((f.name, np.int64 if kind in ("choice", "int", "bool") else np.float64))
    return out


_DTYPES: dict[int, tuple] = {}


def law_record_dtype(law: Law) -> np.dtype:
    """The layout of a law's parameter record (cached per law)."""
    hit = _DTYPES.get(id(law))
    if hit is not None and hit[0] is law:
        return hit[1]
    dt = _law_record_dtype(law)
    _DTYPES[id(law)] = (law, dt)
    return dt


def _law_record_dtype(law: Law) -> np.dtype:
    names = list(NOMINAL_FIELDS)
    fields = [(n, np.float64) for n in NOMINAL_FIELDS]
    for name, dt in _field_codes(law.params):
        if name not in names:
            fields.append((name, dt))
            names.append(name)
    for name in law.derived_fields:
        if name not in names:
            fields.append((name, np.float64))
            names.append(name)
    return np.dtype(fields)


def law_values(law: Law, sc, dtype) -> tuple:
    """One law record (as a tuple in ``dtype``'s field order) from a scenario."""
    nv = sc.nominal_value
    v = {"nm1": nv("m1"), "nm2": nv("m2"), "nload": nv("load_mass"), "nks": nv("ks"),
         "nkap1": nv("kappa1"), "nkap2": nv("kappa2"), "ng": nv("g"), "i_max": sc.limits.i_max}
    sec = sc.section(law.section)
    for f in dataclasses.fields(sec):
        x = getattr(sec, f.name)
        check = f.metadata.get("check", ())
        if check and check[0] == "choice":
            x = list(check[1]).index(x)
        elif check and check[0] == "bool":
            x = int(bool(x))
        elif x is None:
            x = math.nan
        v[f.name] = x
    if law.derived is None:
        return tuple(v[name] for name in dtype.names)
    return lawfiles.call_hook(law, "derived", sc, use=lambda extra: tuple({**v, **extra}[name] for name in dtype.names))


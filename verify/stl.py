"""Requirements in Signal Temporal Logic: formulas, their compiled monitors, RTAMT's reference.

A formula is written as text in RTAMT's syntax (a subset) over the recorded signals of a run
(``maglev.simulate.signal_names(law)``: t, z1, z2, gap1, gap2, v1, v2, x_d, i_cmd1, ..., V,
varpi1, varpi2, z_g1, z_g2, then the law's states and diagnostics, e.g. zeta_hat1, sqrt_arg1),
the derived signal ``v_rise`` and the aliases ``feas1``, ``feas2`` (the law's feasibility
margin, ``sqrt_arg`` for the paper's law), with named constants (:data:`SYMBOLS`: the horizon
``T``, the tail window ``w``, the first fault time ``t_f``, the contact gap ``min_gap``, the
tolerances of :mod:`verify.tolerances`, the paper's reported numbers ...)::

    always[T - w : T]((abs(z1 - x_d) <= TOL_ERROR_M) and (abs(z2 - x_d) <= TOL_ERROR_M))

Grammar: ``implies``, ``or``, ``and``, ``not``; ``always`` and ``eventually``, unbounded or over
``[lo : hi]`` (seconds, expressions of constants); predicates ``e <= e``, ``e >= e`` (``<``,
``>`` alike); arithmetic ``+ - * /``, ``abs( )``, numbers. Temporal operators may not be nested
(every formula of the claims is a Boolean combination of one level of them): that is the
fragment the kernel's monitors compute.

**Semantics** (RTAMT's discrete-time robustness, evaluated at time 0): the trace is the run at
the integrator's accepted points (the default: the run's start and the end of every accepted
step, breakpoint and located event), or, with ``solver.monitor_dt = dt``, on the uniform grid
t_k = k dt, k = 0 .. K = T / dt (:mod:`maglev.monitor`). A run that stops before its horizon
(contact, drop) holds its final state to the horizon, so that "always over the tail window"
sees the magnet where it stopped. A bound [lo : hi] holds the samples whose time lies in it. ``e1 <= e2`` has robustness e2 - e1,
``and``/``or`` min/max, ``not`` minus, ``a implies b`` max(-a, b), ``always``/``eventually`` the
min/max over the samples (+inf/-inf over none). ``v_rise`` at sample k is V_k minus the least V
since its segment started (a segment: varpi1, varpi2 and, for a step reference, x_d constant):
"V does not increase inside constant-fault segments" is ``always(v_rise <= TOL_V_INCREASE)``.

**Computation.** :class:`Monitors` compiles formulas into the kernel's monitor programs
(:mod:`maglev.monitor`): the kernel evaluates each formula's atoms at the grid's samples while it
integrates, with or without recorded signals, and :func:`maglev.simulate.simulate_batch` returns
each formula's robustness as ``rho:<name>``. :func:`rtamt_robustness` evaluates the same formula
with RTAMT's offline discrete-time interpreter on the signals :func:`record` stores at the
monitors' own samples (RTAMT's time stamps are the sample numbers, each window translated into
the sample indices it holds): the reference semantics, against which
``tests/verify/test_stl.py`` checks the compiled monitors, and :func:`robustness` (numpy, the
oracle confirmation's evaluator), to 1e-9 relative. docs/verify-stl.md is the user's guide.

The code lives in three rooms, one job each: :mod:`verify.stl_parser` (the language: named
constants, syntax tree, parser and its limits), :mod:`verify.stl_compiler` (the kernel's monitor
programs) and :mod:`verify.stl_rtamt` (the reference semantics: traces, RTAMT, numpy). This
module keeps their public names importable from one place (what the monitors cost is measured by
:mod:`verify.bench.stl`).
"""

from __future__ import annotations

from .stl_compiler import ROBUSTNESS_PREFIX, Monitors, check_signals, robustness_key, signals_of
from .stl_parser import (ALIASES, MAX_FORMULA_CHARS, MAX_NESTING, MAX_TREE_DEPTH, SYMBOLS, Formula, parse)
from .stl_rtamt import (RTAMT_INSTALL, Trace, oracle_trace, record, robustness, rtamt_robustness, rtamt_text,
                        trace)
from .stl_rtamt import _import_rtamt  # noqa: F401 - verify.cli imports it from here

__all__ = ["Formula", "parse", "Monitors", "SYMBOLS", "ALIASES", "rtamt_robustness", "rtamt_text", "trace",
           "record", "Trace", "robustness", "oracle_trace",
           "signals_of", "check_signals", "ROBUSTNESS_PREFIX", "robustness_key",
           "RTAMT_INSTALL", "MAX_FORMULA_CHARS", "MAX_NESTING", "MAX_TREE_DEPTH"]

"""The calling convention between the compiled kernel and its units (a law, a plant).

The kernel (integrator, events, observer, monitors, run driver) is compiled **once** per
installation, independently of any law or plant. A law or a plant is a small compiled unit of
its own: a few C-callable functions (numba ``cfunc``) whose addresses the kernel receives at run
time, in a vector ``fns`` (indices ``F_*``), and calls indirectly. That is the pattern numbalsoda
uses for its right-hand side (a ``cfunc`` address that the compiled solver calls), here with the
caller compiled by numba too: :func:`call_control` and its siblings are intrinsics that emit
one indirect call. A new law, or an edit of one, compiles only its unit (seconds), never the
kernel. What an indirect call costs against the inlined kernel it replaced is measured by
``maglev-ftc bench`` and written in docs/core.md.

Every unit function takes plain numbers and addresses (``intp``): the kernel passes the data
pointers of its work-array slices, and the unit views them again as arrays of the sizes fixed
here (so bounds checks in a law see the true lengths) and its parameter record as a numba
Record of the law's own dtype (:func:`record_view`). The kernel itself never needs the law's
record layout: it passes a row of the law's records as bytes.

Signatures (all C ABI; ``int32`` results are status codes, 0 = fine):

``control(t, meas, ref, lp, xs, dxs, out, n_xs) -> int32``
    the law's command (:data:`maglev.registry.Law` contract) with ``meas`` (6), ``ref`` (3),
    ``lp`` (its record), ``xs``/``dxs`` (``n_xs`` states and rates), ``out`` (:data:`N_OUT`);
    returns :data:`UNIT_RAISED` if the law raised (an exception, an index out of bounds), else 0.
``lyapunov(t, meas, ref, lp, xs, truth, n_xs) -> float64``
    V of the law's certificate, NaN when the law has none or raised.
``deriv(p, t, y, act, zg, dy, aux, n) -> int32``
    the plant's vector field with ``p`` the kernel's parameter record (PARAM_DTYPE), ``y`` and
    ``dy`` of the plant's ``n`` states, ``act`` (4), ``zg`` (4), ``aux`` (4).
``initialize(p, y, i1, i2, n) -> int32``
    the plant's initial state beyond the positions and velocities.

One more entry in ``fns`` is the core's own: the observer (:mod:`maglev.observer_entry`), a
unit of the core compiled on its own so that a cold compile of the core can build it in a second
process beside the run driver (:mod:`maglev.kernelgen`):

``observe(kind, t0, h, t_stop, y0, y1, K, n, p, lp, n_lp, w, ms, rec, rows, cols, fns) -> int64``
    the integrator's observation hook (:func:`maglev.observer.observe`) with every array of the
    run's context passed as its data address: ``y0``, ``y1`` (NMAX), ``K`` (7 NMAX), ``p`` the
    kernel's parameter record, ``lp`` the law's record bytes (``n_lp``), ``w`` (NW), ``ms``
    (NMS), ``rec`` (``rows`` x ``cols``, C order), ``fns`` (N_FNS).
"""

from __future__ import annotations

import math

import numba as nb
from llvmlite import ir
from numba import types as T
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["NDIAG_MAX", "NLAW_STATES_MAX", "F_CONTROL", "F_LYAPUNOV", "F_DERIV", "F_INITIALIZE", "F_OBSERVE", "N_FNS",
           "N_MEAS", "N_REF", "N_OUT", "N_ACT", "N_TRUTH", "UNIT_RAISED", "CONTROL_SIG", "LYAPUNOV_SIG", "DERIV_SIG",
           "INITIALIZE_SIG", "OBSERVE_SIG", "call_control", "call_lyapunov", "call_deriv", "call_initialize",
           "call_observe", "record_view", "record_address", "data_address", "f8_pointer", "u8_pointer", "i8_pointer",
           "no_lyapunov"]

#: Slots of the ``fns`` vector: the units' entry points, and the core's observer.
F_CONTROL, F_LYAPUNOV, F_DERIV, F_INITIALIZE, F_OBSERVE = range(5)
N_FNS = 5

#: Per-magnet limits of a law's interface: diagnostics, states.
NDIAG_MAX = 4
NLAW_STATES_MAX = 4
#: Lengths of the arrays a unit sees (the law's interface, maglev.registry; the plant's,
#: maglev.plants): 2 commands and NDIAG_MAX diagnostics per magnet in ``out``.
N_MEAS, N_REF, N_OUT, N_ACT, N_TRUTH = 6, 3, 2 + 2 * NDIAG_MAX, 4, 4

#: A unit's status: its Python-level code raised (numba's exceptions: an explicit raise, an
#: index out of bounds under bounds checking, a math domain error).
UNIT_RAISED = 1

_A = T.intp  # an address
CONTROL_SIG = T.int32(T.float64, _A, _A, _A, _A, _A, _A, T.int64)
LYAPUNOV_SIG = T.float64(T.float64, _A, _A, _A, _A, _A, T.int64)
DERIV_SIG = T.int32(_A, T.float64, _A, _A, _A, _A, _A, T.int64)
INITIALIZE_SIG = T.int32(_A, _A, T.float64, T.float64, T.int64)
OBSERVE_SIG = T.int64(T.int64, T.float64, T.float64, T.float64, _A, _A, _A, T.int64, _A, _A, T.int64, _A, _A, _A,
                      T.int64, T.int64, _A)


def _llvm(ty):
    """The LLVM type numba gives a scalar of these signatures at the C ABI."""
    if ty == T.float64:
        return ir.DoubleType()
    if ty == T.int32:
        return ir.IntType(32)
    return ir.IntType(64)  # intp, int64


def _codegen(sig):
    """Code for ``f(address, *args)``: one indirect call of the C function at ``address`` with
    ``sig`` (nothing is inlined, nothing is specialised on the callee)."""
    fnty = ir.FunctionType(_llvm(sig.return_type), [_llvm(a) for a in sig.args])

    def codegen(context, builder, signature, llargs):
        fptr = builder.inttoptr(llargs[0], fnty.as_pointer())
        vals = [context.cast(builder, v, a, b) for v, a, b in zip(llargs[1:], signature.args[1:], sig.args)]
        return builder.call(fptr, vals)

    return sig.return_type(T.intp, *sig.args), codegen


_CONTROL = _codegen(CONTROL_SIG)
_LYAPUNOV = _codegen(LYAPUNOV_SIG)
_DERIV = _codegen(DERIV_SIG)
_INITIALIZE = _codegen(INITIALIZE_SIG)
_OBSERVE = _codegen(OBSERVE_SIG)


@intrinsic
def call_control(typingctx, addr, t, meas, ref, lp, xs, dxs, out, n_xs):
    """The law unit's control at ``addr`` (CONTROL_SIG)."""
    return _CONTROL


@intrinsic
def call_lyapunov(typingctx, addr, t, meas, ref, lp, xs, truth, n_xs):
    """The law unit's certificate at ``addr`` (LYAPUNOV_SIG)."""
    return _LYAPUNOV


@intrinsic
def call_deriv(typingctx, addr, p, t, y, act, zg, dy, aux, n):
    """The plant unit's vector field at ``addr`` (DERIV_SIG)."""
    return _DERIV


@intrinsic
def call_initialize(typingctx, addr, p, y, i1, i2, n):
    """The plant unit's initial state at ``addr`` (INITIALIZE_SIG)."""
    return _INITIALIZE


@intrinsic
def call_observe(typingctx, addr, kind, t0, h, t_stop, y0, y1, K, n, p, lp, n_lp, w, ms, rec, rows, cols, fns):
    """The core's observer at ``addr`` (OBSERVE_SIG)."""
    return _OBSERVE


@intrinsic
def record_view(typingctx, addr, rectype):
    """The numba Record of type ``rectype`` (a typeref) stored at ``addr`` (a view, no copy:
    numba passes records by reference)."""
    rec = rectype.instance_type
    sig = rec(T.intp, rectype)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(rec))

    return sig, codegen


@intrinsic
def record_address(typingctx, rec):
    """The address of a numba Record's data."""
    sig = T.intp(rec)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def data_address(typingctx, arr):
    """The address of an array's first element (a slice's too: slices are views)."""
    if not isinstance(arr, T.Array):
        return None
    sig = T.intp(arr)

    def codegen(context, builder, signature, args):
        ary = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        return builder.ptrtoint(ary.data, ir.IntType(64))

    return sig, codegen


@intrinsic
def f8_pointer(typingctx, addr):
    """A float64 pointer at ``addr``, for ``numba.carray(f8_pointer(addr), n)``."""
    sig = T.CPointer(T.float64)(T.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

    return sig, codegen


@intrinsic
def u8_pointer(typingctx, addr):
    """A uint8 pointer at ``addr``, for ``numba.carray(u8_pointer(addr), n)``."""
    sig = T.CPointer(T.uint8)(T.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

    return sig, codegen


@intrinsic
def i8_pointer(typingctx, addr):
    """An int64 pointer at ``addr``, for ``numba.carray(i8_pointer(addr), n)``."""
    sig = T.CPointer(T.int64)(T.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.IntType(64).as_pointer())

    return sig, codegen


@nb.njit(cache=False)
def no_lyapunov(t, meas, ref, lp, xs, truth):
    """The certificate of a law that has none."""
    return math.nan

"""The compiled unit of one control law: its control and its certificate behind the kernel's
calling convention (:mod:`maglev.abi`).

:mod:`maglev.kernelgen` writes a copy of this file into the kernel cache for each law, with the
binding block below replaced by the law's own (where its compiled functions are imported from,
and its parameter record's layout), and compiles the copy once (``cache=True``): a law's first
use, and its first use after an edit, compile this unit and nothing else. This file itself, bound
to the paper's law, is what a reader, a linter and the tests see.

Each entry point views the kernel's addresses as arrays of the interface's true lengths, so a
law compiled with bounds checking (:data:`maglev.registry.law_function`) that indexes past them
raises, and every exception the law raises (numba's: an explicit ``raise``, an index out of
bounds) is caught here and returned as :data:`maglev.abi.UNIT_RAISED`: the run ends with the
status ``law-error`` instead of the process.
"""

import math

import numba as nb
import numpy as np

from maglev import abi as A

# -- binding: rewritten per law by maglev.kernelgen -------------------------------------------
from maglev.laws.adaptive import control as law_control  # noqa: E402
from maglev.laws.adaptive import lyapunov as law_lyapunov  # noqa: E402

RECORD = [("nm1", "<f8"), ("nm2", "<f8"), ("nload", "<f8"), ("nks", "<f8"), ("nkap1", "<f8"),
          ("nkap2", "<f8"), ("ng", "<f8"), ("i_max", "<f8"), ("k", "<f8"), ("c", "<f8"),
          ("lam", "<f8"), ("zeta_hat0", "<f8"), ("adaptation", "<i8"), ("zeta_min", "<f8"),
          ("zeta_max", "<f8"), ("ng_eq1", "<f8"), ("ng_eq2", "<f8"), ("nks_half1", "<f8"),
          ("nks_half2", "<f8"), ("ninv_kap1", "<f8"), ("ninv_kap2", "<f8")]
# -- end of binding ----------------------------------------------------------------------------

_LP = nb.from_dtype(np.dtype(RECORD))


@nb.cfunc(A.CONTROL_SIG, cache=True, error_model="numpy")
def control(t, meas_a, ref_a, lp_a, xs_a, dxs_a, out_a, n_xs):
    meas = nb.carray(A.f8_pointer(meas_a), A.N_MEAS)
    ref = nb.carray(A.f8_pointer(ref_a), A.N_REF)
    xs = nb.carray(A.f8_pointer(xs_a), n_xs)
    dxs = nb.carray(A.f8_pointer(dxs_a), n_xs)
    out = nb.carray(A.f8_pointer(out_a), A.N_OUT)
    lp = A.record_view(lp_a, _LP)
    try:
        law_control(t, meas, ref, lp, xs, dxs, out)
    except Exception:  # noqa: BLE001 - every failure of the law is the law's status
        return A.UNIT_RAISED
    return 0


@nb.cfunc(A.LYAPUNOV_SIG, cache=True, error_model="numpy")
def lyapunov(t, meas_a, ref_a, lp_a, xs_a, truth_a, n_xs):
    meas = nb.carray(A.f8_pointer(meas_a), A.N_MEAS)
    ref = nb.carray(A.f8_pointer(ref_a), A.N_REF)
    xs = nb.carray(A.f8_pointer(xs_a), n_xs)
    truth = nb.carray(A.f8_pointer(truth_a), A.N_TRUTH)
    lp = A.record_view(lp_a, _LP)
    try:
        return law_lyapunov(t, meas, ref, lp, xs, truth)
    except Exception:  # noqa: BLE001
        return math.nan

"""The core's observer as a unit of its own: :func:`maglev.observer.observe` behind the
calling convention of :mod:`maglev.abi` (``OBSERVE_SIG``), whose address the run driver calls.

It belongs to the core (compiled once per installation, keyed with it: :mod:`maglev.kernelgen`
copies this file into the kernel cache under the core's key, as it copies
:mod:`maglev.kernel_entry`), but compiles apart from the run driver, so that a cold compile of
the core can build it in a second process while the first compiles ``run``: it is about a quarter
of ``run``'s compile (docs/core.md, "Compile once"). Its arithmetic is the observer's, called
with the same arrays: the driver passes their data addresses and this unit views them again with
the sizes fixed by the layout.
"""

import numba as nb

import maglev.abi as _abi
import maglev.field as _field
import maglev.layout as _lay
import maglev.observer as _obs
from maglev.integrate import NMAX

_P = nb.from_dtype(_lay.PARAM_DTYPE)


@nb.cfunc(_abi.OBSERVE_SIG, cache=True, error_model="numpy")
def observe(kind, t0, h, t_stop, y0_a, y1_a, K_a, n, p_a, lp_a, n_lp, w_a, ms_a, rec_a, rows, cols, fns_a):
    c = (_abi.record_view(p_a, _P), nb.carray(_abi.u8_pointer(lp_a), n_lp), nb.carray(_abi.f8_pointer(w_a), _lay.NW),
         nb.carray(_abi.f8_pointer(ms_a), _lay.NMS), nb.carray(_abi.f8_pointer(rec_a), (rows, cols)),
         nb.carray(_abi.i8_pointer(fns_a), _abi.N_FNS))
    y0 = nb.carray(_abi.f8_pointer(y0_a), NMAX)
    y1 = nb.carray(_abi.f8_pointer(y1_a), NMAX)
    K = nb.carray(_abi.f8_pointer(K_a), 7 * NMAX)
    return _obs.observe(_field.closed_loop_rhs, kind, t0, h, t_stop, y0, y1, K, n, c)

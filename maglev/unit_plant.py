"""The compiled unit of one plant model: its vector field and initial state behind the kernel's
calling convention (:mod:`maglev.abi`).

As :mod:`maglev.unit_law`: :mod:`maglev.kernelgen` writes a copy of this file into the kernel
cache for each plant, with the binding block replaced by the plant's own, and compiles the copy
once. The plant sees the kernel's parameter record (PARAM_DTYPE) by reference.
"""

import numba as nb

from maglev import abi as A

# -- binding: rewritten per plant by maglev.kernelgen -----------------------------------------
from maglev.plants import design_deriv as plant_deriv  # noqa: E402
from maglev.plants import design_initialize as plant_initialize  # noqa: E402
# -- end of binding ----------------------------------------------------------------------------

from maglev.layout import PARAM_DTYPE  # noqa: E402 - its layout is part of this unit's cache key

_P = nb.from_dtype(PARAM_DTYPE)


@nb.cfunc(A.DERIV_SIG, cache=True, error_model="numpy")
def deriv(p_a, t, y_a, act_a, zg_a, dy_a, aux_a, n):
    p = A.record_view(p_a, _P)
    y = nb.carray(A.f8_pointer(y_a), n)
    dy = nb.carray(A.f8_pointer(dy_a), n)
    act = nb.carray(A.f8_pointer(act_a), A.N_ACT)
    zg = nb.carray(A.f8_pointer(zg_a), 4)
    aux = nb.carray(A.f8_pointer(aux_a), 4)
    plant_deriv(p, t, y, act, zg, dy, aux)
    return 0


@nb.cfunc(A.INITIALIZE_SIG, cache=True, error_model="numpy")
def initialize(p_a, y_a, i1, i2, n):
    p = A.record_view(p_a, _P)
    y = nb.carray(A.f8_pointer(y_a), n)
    plant_initialize(p, y, i1, i2)
    return 0

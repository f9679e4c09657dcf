"""Powers of a row of lanes at once, for the implicit solver's stages (compiled, numba).

The implicit step costs a chain of fractional powers per lane (see
:func:`~double_integrator_ros.core.kernels.implicit_lanes`), and libm's scalar ``pow`` is
most of its time.  Where it is available this module calls glibc's own vector power
``_ZGVdN4vv_pow`` (libmvec, part of glibc >= 2.22 on x86-64; AVX2 registers), four lanes
per call, at most 1 ulp from libm's ``pow``.  Elsewhere (another OS or architecture, a
CPU without AVX2, numba told to compile for a generic CPU, or
``DOUBLE_INTEGRATOR_VECTOR_POW=0`` in the environment) the same function is a plain loop
over libm's ``pow``.  Either way the power of one lane depends on that lane's numbers only,
so any grouping of lanes gives the same bits; the two builds differ in the last bit of a
power, far below the solver's tolerances (tested in ``test/core/test_vecpow.py``).

:data:`WIDTH` is the number of lanes per call: work arrays have a multiple of it columns
(:func:`padded`), and the spare columns are computed and ignored.
"""

from __future__ import annotations

import os
import platform

import numba as nb
import numpy as np
from llvmlite import binding as llvm
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.core import config as nb_config
from numba.extending import intrinsic

from .compiled import JIT

#: Lanes per vector call (work arrays are padded to a multiple of this).
WIDTH = 4
#: Environment switch: ``0`` forces the scalar loop (part of the numba cache key).
ENV_SWITCH = 'DOUBLE_INTEGRATOR_VECTOR_POW'
_SYMBOL = '_ZGVdN4vv_pow'
_LIBRARY = 'libmvec.so.1'


def _load_libmvec() -> str | None:
    """Make glibc's vector pow known to the JIT linker; None if done, else why not.

    Loaded whatever the switch says, so that code compiled with it (a user's own
    NUMBA_CACHE_DIR holds no key for the switch) still links.
    """
    if platform.system() != 'Linux' or platform.machine().lower() not in ('x86_64', 'amd64'):
        return f'not x86-64 Linux ({platform.system()} {platform.machine()})'
    try:
        llvm.load_library_permanently(_LIBRARY)
    except RuntimeError as exc:
        return f'{_LIBRARY} not loadable: {exc}'
    if not llvm.address_of_symbol(_SYMBOL):
        return f'{_LIBRARY} has no {_SYMBOL}'
    return None


def _vector_pow_reason() -> str | None:
    """None if glibc's vector pow can be used here, else why not."""
    loaded = _load_libmvec()
    if os.environ.get(ENV_SWITCH, '1') == '0':
        return f'{ENV_SWITCH}=0'
    if loaded is not None:
        return loaded
    if nb_config.CPU_NAME not in (None, 'host') or nb_config.CPU_FEATURES is not None:
        return f'numba compiles for CPU {nb_config.CPU_NAME!r} / {nb_config.CPU_FEATURES!r}'
    if '+avx2' not in llvm.get_host_cpu_features().flatten().split(','):
        return 'the CPU has no AVX2'
    return None


#: Why the scalar loop is used, or None when the vector power is in use.
FALLBACK_REASON = _vector_pow_reason()
#: True when :func:`pow_rows` calls glibc's vector power.
VECTOR = FALLBACK_REASON is None


@nb.njit(**JIT)
def padded(n: int) -> int:
    """Columns of a work array for n lanes: n rounded up to a multiple of :data:`WIDTH`."""
    return (n + WIDTH - 1) // WIDTH * WIDTH


@intrinsic
def _vpow4(typingctx, x0, x1, x2, x3, a0, a1, a2, a3):  # noqa: ANN001, ANN202, ARG001
    """(x0^a0, ..., x3^a3) by one call of glibc's AVX2 vector pow."""
    sig = types.UniTuple(types.float64, 4)(*([types.float64] * 8))

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202
        vt = ir.VectorType(ir.DoubleType(), 4)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(vt, [vt, vt]),
                                            _SYMBOL)
        vx = ir.Constant(vt, ir.Undefined)
        va = ir.Constant(vt, ir.Undefined)
        for i in range(4):
            idx = ir.Constant(ir.IntType(32), i)
            vx = builder.insert_element(vx, args[i], idx)
            va = builder.insert_element(va, args[4 + i], idx)
        r = builder.call(fn, [vx, va])
        return context.make_tuple(builder, signature.return_type,
                                  [builder.extract_element(r, ir.Constant(ir.IntType(32), i))
                                   for i in range(4)])

    return sig, codegen


@nb.njit(inline='always', **JIT)
def _pow_rows_vector(S: np.ndarray, src: int, dst: int, arow: int, W: int) -> None:  # noqa: N803
    for j in range(0, W, 4):
        S[dst, j], S[dst, j + 1], S[dst, j + 2], S[dst, j + 3] = _vpow4(
            S[src, j], S[src, j + 1], S[src, j + 2], S[src, j + 3],
            S[arow, j], S[arow, j + 1], S[arow, j + 2], S[arow, j + 3])


@nb.njit(inline='always', **JIT)
def _pow_rows_scalar(S: np.ndarray, src: int, dst: int, arow: int, W: int) -> None:  # noqa: N803
    for j in range(W):
        S[dst, j] = S[src, j] ** S[arow, j]


#: ``pow_rows(S, src, dst, arow, W)``: S[dst, j] = S[src, j] ** S[arow, j] for the lanes
#: j < W (with the vector power, for every column up to :func:`padded` (W)).
pow_rows = _pow_rows_vector if VECTOR else _pow_rows_scalar

"""atan2, asin and exp from glibc's vector maths library (libmvec), for both kernels alike.

The flow angles and the stall blend cost the derivative an ``atan2``, an ``asin`` and an ``exp``
(``aero.aero_angles``). As libm calls they are the batch kernel's one loop over lanes that cannot
vectorise (numba has no vector maths library here: its llvmlite is not built with SVML), and in
the single aircraft's derivative libm's ``atan2`` alone costs about 36 ns (issue 17, twelfth
round, docs/speed.md). glibc (2.35 and later) ships vector versions of these functions with
the x86-64 vector ABI: ``_ZGVdN4vv_atan2`` takes and returns four doubles in an AVX2 register.

- ``atan2_1``, ``asin_1``, ``exp_1``: one value, through the four-lane function with the value
  in every lane (the single aircraft's derivative, and the batch's odd lanes);
- ``atan2_4``, ``asin_4``, ``exp_4``: four lanes ``k .. k+3`` of rows of a two-dimensional
  array (the batch kernel's work array), one call per four lanes.

Each lane of these functions is computed from that lane's inputs alone (a lane outside the fast
path's range is recomputed by a scalar routine, lane by lane), so one value gives the same bits
whichever lanes it shares a call with: a batch lane keeps the single aircraft's bits
(``tests/test_mvec.py`` checks it, special values included). The results are within glibc's
documented 4 ulp of the exact ones (within 1-3 ulp of libm's in the tests).

Where the library or AVX2 is missing (another C library, an older glibc, a processor or numba
target without AVX2) every function falls back to libm's scalar function, in both kernels
alike, so batch and single still agree; ``BACKEND`` says which is in use, and the numba cache's
folder is keyed on it (``sim_core/numba_cache.py``), so that compiled code calling libmvec is
never loaded where the library is missing. ``LGS_LIBMVEC=0`` in the environment forces the
fallback.
"""
from __future__ import annotations

import ctypes
import os
import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

LIBMVEC = "libmvec.so.1"
# name -> (libmvec's AVX2 four-lane symbol, libm's scalar symbol, number of arguments)
FUNCTIONS = {
    "atan2": ("_ZGVdN4vv_atan2", "atan2", 2),
    "asin": ("_ZGVdN4v_asin", "asin", 1),
    "exp": ("_ZGVdN4v_exp", "exp", 1),
}


def _target_has_avx2() -> bool:
    """Whether numba compiles for a processor with AVX2 and FMA (its target, which
    ``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES`` may set apart from the host)."""
    from numba.core import config
    if config.CPU_FEATURES is not None:
        feats = {f[1:] for f in config.CPU_FEATURES.split(",") if f.startswith("+")}
        return {"avx2", "fma"} <= feats
    if config.CPU_NAME is not None and config.CPU_NAME not in ("host", "native"):
        return False   # a named target: its features are not checked here, so keep to libm
    import llvmlite.binding as llvm
    try:
        feats = llvm.get_host_cpu_features()
    except RuntimeError:
        return False
    return bool(feats.get("avx2")) and bool(feats.get("fma"))


def _choose_backend() -> str:
    """"libmvec" if the library, its functions and AVX2 are all there (and not switched off by
    ``LGS_LIBMVEC=0``), else "libm"."""
    if os.environ.get("LGS_LIBMVEC", "1").strip() == "0":
        return "libm"
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        return "libm"
    try:
        lib = ctypes.CDLL(LIBMVEC)
        for vec, _scalar, _n in FUNCTIONS.values():
            getattr(lib, vec)
    except (OSError, AttributeError):
        return "libm"
    if not _target_has_avx2():
        return "libm"
    import llvmlite.binding as llvm
    llvm.load_library_permanently(LIBMVEC)   # so that the JIT resolves the symbols
    return "libmvec"


BACKEND = _choose_backend()

_V4 = ir.VectorType(ir.DoubleType(), 4)
_I32 = ir.IntType(32)


def _vector_fn(builder, name):
    vec, _scalar, n = FUNCTIONS[name]
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(_V4, [_V4] * n), vec)


def _scalar_fn(builder, name):
    _vec, scalar, n = FUNCTIONS[name]
    d = ir.DoubleType()
    return cgutils.get_or_insert_function(builder.module, ir.FunctionType(d, [d] * n), scalar)


def _broadcast(builder, x):
    v = ir.Constant(_V4, ir.Undefined)
    for j in range(4):
        v = builder.insert_element(v, x, _I32(j))
    return v


def _one(name):
    """The intrinsic ``f(x[, y])`` for one float64 value (or two, for atan2)."""
    n = FUNCTIONS[name][2]

    def codegen(context, builder, signature, args):
        if BACKEND == "libmvec":
            r = builder.call(_vector_fn(builder, name), [_broadcast(builder, a) for a in args])
            return builder.extract_element(r, _I32(0))
        return builder.call(_scalar_fn(builder, name), list(args))

    if n == 1:
        @intrinsic
        def one(typingctx, x):
            if x != types.float64:
                return None
            return types.float64(types.float64), codegen
    else:
        @intrinsic
        def one(typingctx, y, x):
            if y != types.float64 or x != types.float64:
                return None
            return types.float64(types.float64, types.float64), codegen
    one.__doc__ = f"``math.{name}`` of one value, from libmvec's four-lane function (module docstring)."
    return one


def _four(name):
    """The intrinsic ``f4(W, out, a[, b], k)``: ``W[out, k:k+4] = f(W[a, k:k+4][, W[b, k:k+4]])``
    for a two-dimensional float64 array ``W`` (rows ``out``, ``a``, ``b``; the caller keeps
    ``k + 4`` within the row). The elements are loaded and stored one by one through the
    array's strides, which LLVM merges into vector loads where it sees them contiguous (the
    batch kernel's work array, whose strides are constants)."""
    n = FUNCTIONS[name][2]

    def codegen(context, builder, signature, args):
        arrty = signature.args[0]
        ary = context.make_array(arrty)(context, builder, value=args[0])
        shape = cgutils.unpack_tuple(builder, ary.shape, 2)
        strides = cgutils.unpack_tuple(builder, ary.strides, 2)
        intp = context.get_value_type(types.intp)
        k = context.cast(builder, args[-1], signature.args[-1], types.intp)

        def ptr(row_arg, row_ty, j):
            row = context.cast(builder, row_arg, row_ty, types.intp)
            return cgutils.get_item_pointer2(context, builder, data=ary.data, shape=shape, strides=strides,
                                             layout=arrty.layout, inds=[row, builder.add(k, intp(j))])

        rows = list(zip(args[1:-1], signature.args[1:-1]))   # out, then the inputs
        ins = []
        for row_arg, row_ty in rows[1:]:
            lanes = [builder.load(ptr(row_arg, row_ty, j)) for j in range(4)]
            ins.append(lanes)
        outs = [ptr(rows[0][0], rows[0][1], j) for j in range(4)]
        if BACKEND == "libmvec":
            vals = []
            for lanes in ins:
                v = ir.Constant(_V4, ir.Undefined)
                for j, x in enumerate(lanes):
                    v = builder.insert_element(v, x, _I32(j))
                vals.append(v)
            r = builder.call(_vector_fn(builder, name), vals)
            for j in range(4):
                builder.store(builder.extract_element(r, _I32(j)), outs[j])
        else:
            fn = _scalar_fn(builder, name)
            for j in range(4):
                builder.store(builder.call(fn, [lanes[j] for lanes in ins]), outs[j])
        return context.get_dummy_value()

    def typer(W, idx):
        if not (isinstance(W, types.Array) and W.dtype == types.float64 and W.ndim == 2):
            return None
        if len(idx) != n + 2 or not all(isinstance(i, types.Integer) for i in idx):
            return None
        return types.void(W, *idx), codegen

    if n == 1:
        @intrinsic
        def four(typingctx, W, out, a, k):
            return typer(W, (out, a, k))
    else:
        @intrinsic
        def four(typingctx, W, out, a, b, k):
            return typer(W, (out, a, b, k))
    four.__doc__ = f"``math.{name}`` of four lanes of a work array, one libmvec call (module docstring)."
    return four


atan2_1 = _one("atan2")
asin_1 = _one("asin")
exp_1 = _one("exp")
atan2_4 = _four("atan2")
asin_4 = _four("asin")
exp_4 = _four("exp")

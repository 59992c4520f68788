"""Fused multiply-adds for the physics: ``fma(a, b, c)`` is ``a * b + c`` rounded once.

LLVM fuses a multiply and an add on its own only where it is allowed to (``fastmath``'s
``contract``), and then only inside a basic block: the single aircraft's code and the batch's
vectorised loops have different blocks, so they would fuse different pairs and stop giving the
same bits (issue 17, tenth round, docs/speed.md). Written out, a fused multiply-add is the same
operation on both paths and on every processor: ``llvm.fma`` is IEEE 754's fusedMultiplyAdd,
exactly rounded, one ``vfmadd`` instruction where the processor has FMA (every AVX2 processor)
and libm's ``fma`` (slower, the same bits) where it has not.

- ``fma(a, b, c)``: a b + c;
- ``dot3(a0, a1, a2, b0, b1, b2)``: a0 b0 + a1 b1 + a2 b2 as fma(a0, b0, fma(a1, b1, a2 b2)),
  the three-term dot product the geometry is made of;
- ``rk4_sum(x, dt, k1, k2, k3, k4)``: RK4's new value of a state, x + dt / 6 (k1 + 2 k2 + 2 k3
  + k4), its last multiply and add fused.

All three are intrinsics (LLVM instructions written where they are called), not numba functions:
numba's own inlining of a function costs compile time for every call site (numba issue 8989,
docs/speed.md, eleventh round), and the struts alone call ``dot3`` a dozen times.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

_F64 = ir.DoubleType()


def _fma(builder, a, b, c):
    f = builder.module.declare_intrinsic("llvm.fma", [_F64], ir.FunctionType(_F64, [_F64, _F64, _F64]))
    return builder.call(f, [a, b, c])


def _all_f64(*args) -> bool:
    return all(a == types.float64 for a in args)


def _sig(n: int):
    """float64 of n float64 arguments."""
    return types.float64(*(types.float64,) * n)


@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (float64)."""
    if not _all_f64(a, b, c):
        return None

    def codegen(context, builder, signature, args):
        return _fma(builder, *args)

    return _sig(3), codegen


@intrinsic
def dot3(typingctx, a0, a1, a2, b0, b1, b2):
    """a0 b0 + a1 b1 + a2 b2 as fma(a0, b0, fma(a1, b1, a2 b2)) (float64)."""
    if not _all_f64(a0, a1, a2, b0, b1, b2):
        return None

    def codegen(context, builder, signature, args):
        x0, x1, x2, y0, y1, y2 = args
        return _fma(builder, x0, y0, _fma(builder, x1, y1, builder.fmul(x2, y2)))

    return _sig(6), codegen


@intrinsic
def rk4_sum(typingctx, x, dt, k1, k2, k3, k4):
    """fma(dt / 6, ((k1 + 2 k2) + 2 k3) + k4, x) (float64): RK4's new value of one state."""
    if not _all_f64(x, dt, k1, k2, k3, k4):
        return None

    def codegen(context, builder, signature, args):
        x, dt, k1, k2, k3, k4 = args
        two = ir.Constant(_F64, 2.0)
        s = builder.fadd(builder.fadd(builder.fadd(k1, builder.fmul(two, k2)), builder.fmul(two, k3)), k4)
        return _fma(builder, builder.fdiv(dt, ir.Constant(_F64, 6.0)), s, x)

    return _sig(6), codegen

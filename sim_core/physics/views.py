"""Arrays the compiled code makes without allocating: views of memory given by address, and
small scratch arrays on the stack.

The single aircraft's derivative and its struts are separate compiled functions (not inlined:
see ``kernel.eval_lane_at``), so their arrays cross a call. numba passes an array argument as
7 to 11 words (meminfo, parent, size, item size, data, shape, strides); an address is one word,
and the callee rebuilds the array with ``f64_view`` / ``i64_view``, its dimensions compile-time
constants where they are literal in the code (issue 17, tenth round).
"""
from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import populate_array


def _make_view(dtype):
    """An intrinsic ``view(address, shape)``: the C-contiguous array of ``dtype`` and ``shape``
    (a tuple of integers, literal ones constant in the code) at ``address``, without a meminfo
    (nothing to count references of: the caller keeps the memory alive)."""
    @intrinsic
    def view(typingctx, addr, shape):
        if not isinstance(addr, types.Integer) or not isinstance(shape, types.BaseTuple):
            return None
        nd = len(shape)
        arrty = types.Array(dtype, nd, "C")

        def codegen(context, builder, sig, args):
            intp = context.get_value_type(types.intp)
            ptr = builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))
            dims = [context.cast(builder, builder.extract_value(args[1], i), shape[i], types.intp)
                    for i in range(nd)]
            item = context.get_abi_sizeof(context.get_data_type(dtype))
            strides = [intp(item)] * nd
            for i in range(nd - 2, -1, -1):
                strides[i] = builder.mul(strides[i + 1], dims[i + 1])
            ary = context.make_array(arrty)(context, builder)
            populate_array(ary, data=ptr, shape=dims, strides=strides, itemsize=intp(item), meminfo=None)
            return ary._getvalue()
        return arrty(addr, shape), codegen
    return view


f64_view = _make_view(types.float64)
i64_view = _make_view(types.int64)


@intrinsic
def stack_array(typingctx, rows, cols):
    """A C-contiguous float64 array of ``rows`` x ``cols`` (constants) on the stack of the
    function it is inlined into, uninitialised, without a meminfo (no allocation, nothing to
    count references of)."""
    if not (isinstance(rows, types.IntegerLiteral) and isinstance(cols, types.IntegerLiteral)):
        return None
    nr, nc = rows.literal_value, cols.literal_value
    arrty = types.Array(types.float64, 2, "C")

    def codegen(context, builder, sig, args):
        data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=nr * nc)
        ary = context.make_array(arrty)(context, builder)
        intp = context.get_value_type(types.intp)
        populate_array(ary, data=data, shape=[intp(nr), intp(nc)], strides=[intp(nc * 8), intp(8)],
                       itemsize=intp(8), meminfo=None)
        return ary._getvalue()
    return arrty(rows, cols), codegen

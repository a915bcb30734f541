"""``lowest_bit(x)``: the index of the lowest set bit of a non-zero int64, from numba
code (LLVM's ``llvm.cttz``: one instruction where the CPU has it).

A route's processor bits are walked with it, set bit after set bit, lowest first
(``while cores: p = lowest_bit(cores); ...; cores &= cores - 1``), instead of
shifting through every bit below the highest (docs/performance.md §10).
"""
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

_I1 = ir.IntType(1)
_I64 = ir.IntType(64)


@intrinsic
def lowest_bit(typingctx, x):
    if not isinstance(x, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        v = context.cast(builder, args[0], signature.args[0], types.int64)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(_I64, [_I64, _I1]),
                                            "llvm.cttz.i64")
        # (zero is not poison here: cttz(0) = 64; callers pass x != 0)
        return builder.call(fn, [v, ir.Constant(_I1, 0)])

    return types.int64(x), codegen

"""Subnormal flushing for the compiled kernels (x86's FTZ/DAZ bits of MXCSR).

numba has no way to set the floating-point mode, so these are two LLVM intrinsics
(``stmxcsr``/``ldmxcsr``), callable from numba code. Why the kernels need them: see
``_kernels_numba``'s docstring.
"""

from __future__ import annotations

import platform

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: x86's MXCSR bits flush-to-zero and denormals-are-zero.
_FTZ_DAZ = 0x8040
X86 = platform.machine().lower() in ("x86_64", "amd64", "i386", "i686")


def _mxcsr_call(builder, name: str, slot) -> None:
    fnty = ir.FunctionType(ir.VoidType(), [ir.IntType(8).as_pointer()])
    fn = cgutils.get_or_insert_function(builder.module, fnty, f"llvm.x86.sse.{name}")
    builder.call(fn, [builder.bitcast(slot, ir.IntType(8).as_pointer())])


@intrinsic
def flush_subnormals(typingctx):
    """Make this thread's x86 arithmetic flush subnormal numbers to zero; returns the
    previous control word for ``restore_fpenv``.

    Zeroing small entries in the code would not be enough: a product of normal numbers
    can still land in the subnormal range (a learned transition of 1e-34 times a small
    forward entry), and producing a subnormal costs as much as reading one.
    """
    def codegen(context, builder, signature, args):
        slot = cgutils.alloca_once(builder, ir.IntType(32))
        _mxcsr_call(builder, "stmxcsr", slot)
        old = builder.load(slot)
        builder.store(builder.or_(old, ir.Constant(ir.IntType(32), _FTZ_DAZ)), slot)
        _mxcsr_call(builder, "ldmxcsr", slot)
        return old
    return types.int32(), codegen


@intrinsic
def restore_fpenv(typingctx, old):
    """Put back the control word ``flush_subnormals`` returned."""
    def codegen(context, builder, signature, args):
        slot = cgutils.alloca_once(builder, ir.IntType(32))
        builder.store(args[0], slot)
        _mxcsr_call(builder, "ldmxcsr", slot)
        return context.get_dummy_value()
    return types.void(types.int32), codegen




if not X86:  # no MXCSR: the kernels run without flushing (same numbers, slower then)
    from numba import njit

    @njit(cache=True)
    def flush_subnormals():  # noqa: F811
        return 0

    @njit(cache=True)
    def restore_fpenv(old):  # noqa: F811
        pass

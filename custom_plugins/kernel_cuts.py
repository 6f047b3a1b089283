"""Where a computation is cut into kernels of its own, so that one compiled kernel serves every
caller: its inputs evaluated at one width, its outputs evaluated before anything uses them.

LLVM's time grows faster than a kernel's size, and Dr.Jit compiles a kernel for every distinct
fused computation. Fused into each caller, native's tests cost a cold render 0.4-0.65 s each
(the bunny: 2.9 s of its 3.2 s of LLVM); cut out, one 86 ms compile serves them all.
"""

import drjit as dr
import mitsuba as mi
import numpy as np


def kernel_inputs(*values):
    """``values`` evaluated, at one width (a literal or width-1 value broadcast), in memory
    Dr.Jit reads aligned, so that the kernel reading them is the same whatever computed them."""
    width = max(dr.width(v) for v in values)
    first = dr.zeros(mi.UInt32, width)
    values = [v if dr.width(v) == width else dr.gather(type(v), v, first) for v in values]
    given = [all(p.state == dr.VarState.Evaluated for p in _parts(v)) for v in values]
    dr.make_opaque(*values)
    # (only arrays that were there already can map numpy's memory: what make_opaque evaluated
    # is Dr.Jit's own)
    copy = [k for k, v in enumerate(values) if given[k] and _unaligned(v)]
    if copy:
        # (the index opaque, or Dr.Jit would see the identity and hand back the array itself)
        every = dr.arange(mi.UInt32, width) + dr.opaque(mi.UInt32, 0, width)
        for k in copy:
            values[k] = dr.gather(type(values[k]), values[k], every)
        dr.make_opaque(*(values[k] for k in copy))
    return values


def aligned(values, dtype=None):
    """A copy of numpy ``values`` at a 64-byte boundary: the Dr.Jit array made from it maps
    that memory and reads it aligned (elsewhere a copy kernel, launched or not by where numpy's
    allocation fell)."""
    values = np.asarray(values, dtype=dtype)
    flat = values.ravel()
    room = np.empty(flat.nbytes + 64, dtype=np.uint8)
    start = -room.ctypes.data % 64
    out = room[start:start + flat.nbytes].view(flat.dtype)
    out[:] = flat
    return out.reshape(values.shape)


def _unaligned(value):
    """Whether an evaluated array maps memory off a 64-byte boundary (an array made from numpy
    maps numpy's memory, wherever numpy's allocation falls): Dr.Jit reads it unaligned, and
    that is another kernel."""
    return any(np.asarray(p).ctypes.data % 64 for p in _parts(value))


def _parts(value):
    """The flat arrays of a Dr.Jit value (a 3-vector's components)."""
    return [value[k] for k in range(len(value))] if dr.depth_v(value) > 1 else [value]


def kernel_outputs(*values):
    """``values``, evaluated now: the kernel ends with them."""
    dr.eval(*values)
    return values

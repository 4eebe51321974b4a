"""Calls into the compiled Pinocchio evaluator (:mod:`projctl.model.native`) from numba, and the
terms of an evaluation read from its buffers.

``ev`` is an :class:`~.layout.EvaluatorHandle`. The C function is called through its address
(an integer), not a ctypes object: numba re-types a ctypes object on every call (about
2 us), and a constant address could not be cached on disk."""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

from ._jit import jit as _jit
from .dynamics import constrained_qdd
from .frame_maps import _terms, frame_maps


@intrinsic
def _evaluate_call(typingctx, address, handle, q, v, count, mode, M, nle, g, H, J, acc):
    sig = types.int64(address, handle, q, v, count, mode, M, nle, g, H, J, acc)

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        dptr = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(i64, [ir.IntType(8).as_pointer(), dptr, dptr, i64, i64] + [dptr] * 6)

        def data(ty, value):
            return builder.bitcast(context.make_array(ty)(context, builder, value).data, dptr)

        tys = signature.args
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        arrays = [data(tys[i], args[i]) for i in (2, 3)]
        buffers = [data(tys[i], args[i]) for i in range(6, 12)]
        return builder.call(fn, [builder.inttoptr(args[1], ir.IntType(8).as_pointer()), *arrays, args[4], args[5],
                                 *buffers])

    return sig, codegen


@_jit
def native_pass(ev, q, qdot, count, mode):
    """One Pinocchio pass of the compiled evaluator at (q, q_dot) for the first ``count``
    frames; mode 0 placements, 1 and Jacobians, 2 and M, nle, g, accelerations."""
    address, handle, M, nle, g, H, J, acc = ev
    qc = np.ascontiguousarray(q)
    vc = np.ascontiguousarray(qdot)
    return _evaluate_call(address, handle, qc, vc, np.int64(count), np.int64(mode), M, nle, g, H, J, acc)


@_jit
def native_terms(ev, plan, q, qdot, frames, maps, rows):
    """:func:`evaluate_terms` from one compiled Pinocchio pass."""
    native_pass(ev, q, qdot, frames, 2)
    ints, S, Rt, pt = plan
    M, val, jac, drift = _terms(ints, S, Rt, pt, ev.H, ev.J, ev.acc, qdot, maps, rows, ev.M)
    return M, ev.nle - ev.g, ev.g.copy(), val, jac, drift


@_jit
def native_values(ev, plan, q, frames, maps, rows):
    """The values of the first ``maps`` frame maps at q (placements only): :func:`native_maps`
    mode 0, handing one array back to Python instead of two."""
    return native_maps(ev, plan, q, frames, maps, rows, 0)[0]


@_jit
def native_maps(ev, plan, q, frames, maps, rows, mode):
    """Values (mode 0) or values and Jacobians (mode 1) of the first ``maps`` frame maps at q."""
    N = q.size
    zero = np.zeros(N)
    native_pass(ev, q, zero, frames, mode)
    ints, S, Rt, pt = plan
    val = np.zeros(rows)
    jac = np.zeros((rows, N))
    frame_maps(ints[:maps], S, Rt, pt, ev.H, ev.J, ev.acc, zero, val, jac, val, mode)
    return val, jac


@_jit
def native_qdd(ev, plan, q, qdot, frames, maps, rows, tau, alpha, beta, rtol):
    """:func:`plant_qdd` from one compiled Pinocchio pass (whose M has both triangles)."""
    native_pass(ev, q, qdot, frames, 2)
    ints, S, Rt, pt = plan
    phi = np.zeros(rows)
    A = np.zeros((rows, qdot.size))
    drift = np.zeros(rows)
    frame_maps(ints[:maps], S, Rt, pt, ev.H, ev.J, ev.acc, qdot, phi, A, drift, 2)
    return constrained_qdd(ev.M, ev.nle, tau, A, drift, phi, qdot, alpha, beta, rtol)

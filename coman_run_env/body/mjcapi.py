"""Calling MuJoCo's C API from numba-compiled code.

numba cannot cache functions that hold ``ctypes`` function pointers as globals, so the compiled kernels receive the
C function addresses, and the ``mjModel*`` / ``mjData*`` addresses, as plain ``int64`` values and call through a
numba intrinsic that casts the integer back to a function pointer (``call_model_data``). Both survive
``cache=True`` because nothing process-specific is baked into the compiled code.

Under ``NUMBA_DISABLE_JIT=1`` intrinsics cannot run, so the same names are bound to pure-Python equivalents that call
the very same addresses through ``ctypes`` (slow, for debugging only). Either way the caller passes only integers.

Most functions called this way have the signature ``void f(const mjModel* m, mjData* d)``
(``mj_step``, ``mj_forward``, ``mj_step1``, ``mj_step2``, ...): ``call_model_data``. ``mj_solveM``
(``void f(const mjModel* m, mjData* d, mjtNum* x, const mjtNum* y, int n)``) has its own caller, ``call_solve``.
"""

from __future__ import annotations

import ctypes
import glob
import os

import mujoco
import numpy as np
from numba import config, types
from numba.extending import intrinsic


def _find_libmujoco() -> str:
    """Path of the MuJoCo shared library shipped with the ``mujoco`` Python package."""
    here = os.path.dirname(mujoco.__file__)
    exact = os.path.join(here, "libmujoco.so." + mujoco.__version__)
    if os.path.exists(exact):
        return exact
    found = sorted(glob.glob(os.path.join(here, "libmujoco.so*")) + glob.glob(os.path.join(here, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(here, "mujoco*.dll")))
    if not found:
        raise OSError(f"cannot find the MuJoCo shared library next to {mujoco.__file__}")
    return found[0]


_LIB = ctypes.CDLL(_find_libmujoco())


def _addr(name: str) -> int:
    return int(ctypes.cast(getattr(_LIB, name), ctypes.c_void_p).value)


MJ_STEP: int = _addr("mj_step")
"""Address of ``mj_step(m, d)`` (checks, ``mj_forward``, then the model's integrator)."""
MJ_FORWARD: int = _addr("mj_forward")
"""Address of ``mj_forward(m, d)`` (all stages up to ``qacc``; no state change)."""
MJ_SOLVEM: int = _addr("mj_solveM")
"""Address of ``mj_solveM(m, d, x, y, n)``: x = M⁻¹·y for n rows, with the factorisation from ``mj_factorM``."""
MJ_STEP1: int = _addr("mj_step1")
MJ_STEP2: int = _addr("mj_step2")

LEAN_FORWARD: tuple[int, ...] = tuple(_addr(n) for n in (
    "mj_kinematics", "mj_comPos", "mj_crb", "mj_factorM", "mj_fwdVelocity", "mj_fwdAcceleration",
    "mj_fwdConstraint"))
"""The stages of ``mj_forward`` that produce ``qacc`` for a model without contacts, constraints, tendons, actuators
or sensors: kinematics, COM positions, composite inertia, M factorization, velocity stage (passive forces, bias),
smooth acceleration, constraint stage (copies qacc_smooth into qacc when disabled). It skips camera/light poses,
collision and the other empty position stages (measured ~20 % cheaper than ``mj_forward`` here, identical qacc).
Derived quantities such as ``cam_xpos`` are then stale: call ``mujoco.mj_forward`` before rendering."""

_CFUNC_MD = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
_CFUNC_SOLVE = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int)


def model_address(model: mujoco.MjModel) -> int:
    """Address of the C ``mjModel`` behind a Python ``MjModel``."""
    return int(model._address)


def data_address(data: mujoco.MjData) -> int:
    """Address of the C ``mjData`` behind a Python ``MjData``."""
    return int(data._address)


def array_address(a: np.ndarray) -> int:
    """Address of the first element of a (C-contiguous float64) array, e.g. ``data.sensordata``."""
    if a.dtype != np.float64 or not a.flags.c_contiguous:
        raise ValueError("array_address needs a C-contiguous float64 array")
    return int(a.ctypes.data)


def call_from_python(fnaddr: int, mptr: int, dptr: int) -> None:
    """Call ``void f(mjModel*, mjData*)`` at ``fnaddr`` from Python (ctypes), e.g. for tests."""
    _CFUNC_MD(int(fnaddr))(ctypes.c_void_p(int(mptr)), ctypes.c_void_p(int(dptr)))


def solve_from_python(fnaddr: int, mptr: int, dptr: int, x: np.ndarray, y: np.ndarray) -> None:
    """Call ``mj_solveM``-like ``f(m, d, x, y, 1)`` at ``fnaddr`` from Python (ctypes): x = M⁻¹·y for one row (both
    C-contiguous float64 vectors of length nv)."""
    _CFUNC_SOLVE(int(fnaddr))(ctypes.c_void_p(int(mptr)), ctypes.c_void_p(int(dptr)), ctypes.c_void_p(x.ctypes.data),
                              ctypes.c_void_p(y.ctypes.data), 1)


if config.DISABLE_JIT:  # pure-Python debugging path: same integer interface, through ctypes

    call_model_data = call_from_python
    call_solve = solve_from_python

    def f64_view(addr: int, n: int) -> np.ndarray:
        """A float64[n] view of memory at ``addr`` (e.g. ``mjData.sensordata``)."""
        if n <= 0:
            return np.zeros(0)
        return np.ctypeslib.as_array((ctypes.c_double * int(n)).from_address(int(addr)))

else:

    @intrinsic
    def call_model_data(typingctx, fnaddr, mptr, dptr):  # type: ignore[no-untyped-def]
        """Call ``void f(mjModel*, mjData*)`` at address ``fnaddr`` (all three arguments are integers)."""
        sig = types.void(types.intp, types.intp, types.intp)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            from llvmlite import ir

            fa, m, d = args
            i8p = ir.IntType(8).as_pointer()
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
            fn = builder.inttoptr(fa, fnty.as_pointer())
            builder.call(fn, [builder.inttoptr(m, i8p), builder.inttoptr(d, i8p)])
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def call_solve(typingctx, fnaddr, mptr, dptr, x, y):  # type: ignore[no-untyped-def]
        """Call ``void f(mjModel*, mjData*, double* x, const double* y, int n)`` at ``fnaddr`` with n = 1 row:
        ``x = M⁻¹·y`` for ``mj_solveM``. ``x`` and ``y`` are C-contiguous float64 arrays of at least nv entries."""
        if not (isinstance(x, types.Array) and isinstance(y, types.Array) and x.dtype == types.float64
                and y.dtype == types.float64):
            return None
        sig = types.void(types.intp, types.intp, types.intp, x, y)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            from llvmlite import ir

            fa, m, d, xa, ya = args
            i8p = ir.IntType(8).as_pointer()
            dp = ir.DoubleType().as_pointer()
            xs = context.make_array(signature.args[3])(context, builder, xa)
            ys = context.make_array(signature.args[4])(context, builder, ya)
            fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p, dp, dp, ir.IntType(32)])
            fn = builder.inttoptr(fa, fnty.as_pointer())
            builder.call(fn, [builder.inttoptr(m, i8p), builder.inttoptr(d, i8p), xs.data, ys.data,
                              ir.Constant(ir.IntType(32), 1)])
            return context.get_dummy_value()

        return sig, codegen

    @intrinsic
    def _f64_ptr(typingctx, addr):  # type: ignore[no-untyped-def]
        sig = types.CPointer(types.float64)(types.intp)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            from llvmlite import ir

            return builder.inttoptr(args[0], ir.DoubleType().as_pointer())

        return sig, codegen

    from numba import carray, njit

    @njit(cache=True)
    def f64_view(addr: int, n: int) -> np.ndarray:
        """A float64[n] view of memory at ``addr`` (e.g. ``mjData.sensordata``); no copy."""
        return carray(_f64_ptr(addr), (n,))

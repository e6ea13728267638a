"""How the package compiles its hot kernels: :data:`kernel` and :data:`inline_kernel`.

Both are ``numba.njit`` with ``cache=True`` (compiled once, kept on disk beside the sources) and ``_nrt=False``:
without numba's reference-counting runtime (NRT). The kernels work on flat float64/int64 arrays that their Python
owners allocate (docs/architecture.md#principles). Inside, they only index them and take views
(slices) of them, and never allocate. Under NRT every such view costs an atomic increment and decrement of its
parent's reference count. In the closed loop those counts took about 40 % of the time (docs/results.md#speed); without
them the loop runs about 1.7× as fast, and every number is the same (the golden-trajectory test).

A function compiled this way cannot allocate an array or receive one from a function it calls: numba refuses it at
compile time. The few functions that do (the simulation's tick loop, the diagnostic PD driver, MuJoCo's sensor view)
keep ``numba.njit(cache=True)``; they may call these kernels, and pass arrays to them or take arrays from them. numba
hands a caller's setting on to a callee that does not set its own, so a function that needs NRT and is called from a
kernel says ``_nrt=True`` (``body.physics._mujoco_plates``). ``_nrt`` is numba's own target option for this
(``numba.core.options``).
"""

from __future__ import annotations

from numba import njit

kernel = njit(cache=True, _nrt=False)
"""Decorator of a hot compiled function that never allocates (module docstring)."""

inline_kernel = njit(cache=True, _nrt=False, inline="always")
""":data:`kernel`, inlined into its callers by numba (small helpers called per contact row or per muscle)."""

numpy_errors_kernel = njit(cache=True, _nrt=False, error_model="numpy")
""":data:`kernel` with numpy's error model: a float division by zero gives inf or NaN instead of raising, so numba
drops the zero check from the loop (the branch-free muscle step uses it)."""

numpy_errors_inline_kernel = njit(cache=True, _nrt=False, error_model="numpy", inline="always")
""":data:`numpy_errors_kernel`, inlined into its callers."""

KERNEL_DECORATORS: tuple[str, ...] = ("kernel", "inline_kernel", "numpy_errors_kernel", "numpy_errors_inline_kernel")
"""The names of this module's decorators (tests/test_code_shape.py recognises a kernel by them)."""

"""The code-shape bars of the project: short files, short functions, compiled kernels with few positional arguments.

- no Python file in ``coman_run_env/``, ``baselines/``, ``train/`` or ``eval/`` over 600 lines;
- no function (or method) over 60 lines, except the numba-compiled kernels (decorated with ``njit`` / ``jit``),
  whose length follows from keeping the 1 ms tick in one compiled loop;
- no compiled kernel with more than 12 positional arguments (related arrays travel grouped, as tuples or blocks);
- every compiled function of the package is a ``coman_run_env.compiled`` kernel (no reference counting), except the
  few that allocate, each named with its reason in :data:`NEEDS_NRT`.

Each test lists every violation it finds, so one failure shows the whole clean-up left to do.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from coman_run_env.compiled import KERNEL_DECORATORS

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("coman_run_env", "baselines", "train", "eval")
MAX_FILE_LINES = 600
MAX_FUNCTION_LINES = 60
MAX_KERNEL_POSITIONAL = 12
COMPILERS = {"njit", "jit", *KERNEL_DECORATORS}
NEEDS_NRT = {
    "coman_run_env/simulation.py:_advance_kernel": "allocates the tick loop's torque buffer",
    "coman_run_env/body/physics.py:pd_hold_kernel": "allocates its torque and noise buffers",
    "coman_run_env/body/physics.py:_mujoco_plates": "takes MuJoCo's sensor array as a view from mjcapi.f64_view",
    "coman_run_env/body/mjcapi.py:f64_view": "returns a view of MuJoCo's memory",
}
"""Compiled functions that keep numba's reference counting, and why (coman_run_env.compiled)."""


def _sources() -> list[Path]:
    return sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py"))


def _decorator_name(node: ast.expr) -> str:
    """``njit`` for ``@njit``, ``@nb.njit``, ``@njit(cache=True)`` and ``@numba.njit(...)``."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    if isinstance(node, ast.Name):
        return node.id
    return ""


def _functions(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def _is_kernel(fn: ast.FunctionDef) -> bool:
    return any(_decorator_name(d) in COMPILERS for d in fn.decorator_list)


def _length(fn: ast.FunctionDef) -> int:
    """Lines from the ``def`` (decorators excluded) to the function's last line."""
    return fn.end_lineno - fn.lineno + 1


def _parsed() -> list[tuple[str, ast.AST]]:
    return [(str(p.relative_to(ROOT)), ast.parse(p.read_text(), filename=str(p))) for p in _sources()]


def test_the_checker_sees_the_package_sources():
    names = {str(p.relative_to(ROOT)) for p in _sources()}
    assert "coman_run_env/simulation.py" in names and "train/optimize.py" in names


@pytest.mark.parametrize("source, expected", [
    ("@njit\ndef f(): pass", True),
    ("@nb.njit(cache=True)\ndef f(): pass", True),
    ("@numba.jit(nopython=True)\ndef f(): pass", True),
    ("@kernel\ndef f(): pass", True),
    ("@inline_kernel\ndef f(): pass", True),
    ("@staticmethod\ndef f(): pass", False),
    ("def f(): pass", False),
])
def test_compiled_kernels_are_recognised_by_their_decorator(source, expected):
    fn = next(_functions(ast.parse(source)))
    assert _is_kernel(fn) is expected


def test_no_package_file_is_longer_than_600_lines():
    long_files = []
    for p in _sources():
        n = len(p.read_text().splitlines())
        if n > MAX_FILE_LINES:
            long_files.append(f"{p.relative_to(ROOT)}: {n} lines")
    assert not long_files, "files over 600 lines:\n" + "\n".join(long_files)


def test_no_function_outside_the_compiled_kernels_is_longer_than_60_lines():
    long_functions = []
    for name, tree in _parsed():
        for fn in _functions(tree):
            if not _is_kernel(fn) and _length(fn) > MAX_FUNCTION_LINES:
                long_functions.append(f"{name}:{fn.lineno} {fn.name}: {_length(fn)} lines")
    assert not long_functions, "functions over 60 lines:\n" + "\n".join(long_functions)


def test_no_compiled_kernel_takes_more_than_12_positional_arguments():
    wide = []
    for name, tree in _parsed():
        for fn in _functions(tree):
            n = len(fn.args.posonlyargs) + len(fn.args.args)
            if _is_kernel(fn) and n > MAX_KERNEL_POSITIONAL:
                wide.append(f"{name}:{fn.lineno} {fn.name}: {n} positional arguments")
    assert not wide, "kernels with more than 12 positional arguments:\n" + "\n".join(wide)


def _without_nrt(fn: ast.FunctionDef) -> bool:
    """Decorated with one of ``compiled.KERNEL_DECORATORS``, or with ``njit(..., _nrt=False)``."""
    for d in fn.decorator_list:
        if _decorator_name(d) in KERNEL_DECORATORS:
            return True
        if isinstance(d, ast.Call) and any(k.arg == "_nrt" and isinstance(k.value, ast.Constant)
                                           and k.value.value is False for k in d.keywords):
            return True
    return False


def test_every_compiled_function_of_the_package_runs_without_reference_counting_or_says_why():
    counted = []
    for name, tree in _parsed():
        if not name.startswith("coman_run_env/"):
            continue
        for fn in _functions(tree):
            if _is_kernel(fn) and not _without_nrt(fn) and f"{name}:{fn.name}" not in NEEDS_NRT:
                counted.append(f"{name}:{fn.lineno} {fn.name}")
    assert not counted, "compiled with reference counting (use coman_run_env.compiled.kernel):\n" + "\n".join(counted)


def test_the_hot_loop_is_compiled_without_reference_counting():
    from coman_run_env.body.integrators import step_rk4
    from coman_run_env.body.physics import physics_tick
    from coman_run_env.control.controller import controller_tick
    from coman_run_env.task.fitness_accumulators import metrics_update

    for f in (physics_tick, step_rk4, controller_tick, metrics_update):
        assert f.targetoptions.get("_nrt") is False, f.py_func.__name__

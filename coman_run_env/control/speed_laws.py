"""The speed laws compiled for the controller kernel (docs/controller.md#speed-laws).

Each of the 8 speed-modulated quantities (layout.SPEED_LAW_NAMES) is max(K + L v* + M v*², 0) of v* = v_ref − v_c
[m/s]; the one implementation is :func:`coman_run_env.params.specs.speed_law_value`, compiled here.
"""

from __future__ import annotations

import numpy as np

from coman_run_env.compiled import kernel

from .. import layout as L
from ..params.specs import speed_law_value as _speed_law_value

__all__ = ["speed_law_value", "eval_speed_laws"]

speed_law_value = kernel(_speed_law_value)
"""Compiled :func:`coman_run_env.params.specs.speed_law_value`: law ``i`` of ``coef`` at v* [m/s]."""


@kernel
def eval_speed_laws(coef: np.ndarray, v_star: float, out: np.ndarray) -> None:
    """Evaluate the 8 speed laws: out[i] = max(K_i + L_i v* + M_i v*², 0).

    Args:
        coef: float64[24], (K, L, M) per law in layout.SPEED_LAW_NAMES order (M = 0 for linear laws).
        v_star: v_ref − v_c [m/s] (0 before the 6th strike).
        out: float64[8] written.
    """
    for i in range(L.N_LAWS):
        out[i] = speed_law_value(coef, i, v_star)

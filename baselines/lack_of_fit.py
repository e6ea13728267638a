"""Polynomial speed laws of replicated optimisations and the lack-of-fit F-test that picks their order.

The key-parameter study (``baselines.speed_study``) repeats an optimisation several times at each of several target
speeds. Each finished optimisation gives one point (x = its measured speed [m/s], y = one optimised parameter). For a
polynomial order k in {0, 1, 2}:

* the polynomial is least-squares fitted to *all* points (x_ij, y_ij) (i = target speed, j = repeat), in powers of
  (x − x_c) with x_c the speed-law centre (1.5 m/s), so its coefficients are the law's K, L, M directly;
* it is evaluated at each group's mean measured speed x̄_i;
* lack-of-fit sum of squares SS_lof = Σ_i n_i (ȳ_i − ŷ(x̄_i))², pure-error sum of squares SS_pe = Σ_ij (y_ij − ȳ_i)²,
  with dof_lof = m − (k + 1) (m groups) and dof_pe = N − m (N points);
* F = (SS_lof / dof_lof) / (SS_pe / dof_pe) and p = P(F_{dof_lof, dof_pe} > F) (``scipy.stats.f.sf``).

A large p means the repeats' scatter explains the groups' distance from the polynomial: order k is not rejected.
The paper chose, per parameter, the order with the highest p-value (:data:`HIGHEST_P`); the original analysis script
also prints the lowest order with p above 0.1 (:data:`FIRST_ABOVE`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from coman_run_env.validation import check_choice

ORDERS: tuple[int, ...] = (0, 1, 2)
HIGHEST_P = "highest_p"
"""Selection rule: the order with the highest p-value (ties: the lower order). The paper's rule."""
FIRST_ABOVE = "first_above"
"""Selection rule: the lowest order whose p-value exceeds a threshold (``None`` if none does)."""
SELECTION_RULES: tuple[str, ...] = (HIGHEST_P, FIRST_ABOVE)


@dataclass(frozen=True)
class Groups:
    """Replicated observations of one parameter: one entry per target speed.

    Attributes:
        x: per group, the measured speeds of its repeats [m/s].
        y: per group, the parameter values of its repeats (same shapes as ``x``).
    """

    x: tuple[np.ndarray, ...]
    y: tuple[np.ndarray, ...]

    @classmethod
    def from_lists(cls, x: Sequence[Sequence[float]], y: Sequence[Sequence[float]]) -> Groups:
        """Validated groups (ValueError for mismatched shapes, non-finite values or an empty group)."""
        if len(x) != len(y):
            raise ValueError(f"{len(x)} speed groups but {len(y)} value groups")
        gx, gy = [], []
        for i, (xi, yi) in enumerate(zip(x, y, strict=True)):
            xi, yi = np.asarray(xi, dtype=float).ravel(), np.asarray(yi, dtype=float).ravel()
            if xi.shape != yi.shape or xi.size == 0:
                raise ValueError(f"group {i}: {xi.size} speeds for {yi.size} values (need equal, >= 1)")
            if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(yi))):
                raise ValueError(f"group {i} has non-finite entries")
            gx.append(xi)
            gy.append(yi)
        return cls(tuple(gx), tuple(gy))

    @property
    def n_groups(self) -> int:
        return len(self.x)

    @property
    def n_points(self) -> int:
        return int(sum(g.size for g in self.x))

    def all_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Every (x, y) point, concatenated over the groups."""
        return np.concatenate(self.x), np.concatenate(self.y)

    def means(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-group mean speed x̄_i and mean value ȳ_i."""
        return np.array([g.mean() for g in self.x]), np.array([g.mean() for g in self.y])


def fit_polynomial(x: np.ndarray, y: np.ndarray, order: int, center: float) -> np.ndarray:
    """Least-squares coefficients (c_0, …, c_order) of y ≈ Σ c_k (x − center)^k.

    With ``center`` = the speed-law centre v_c, c_0, c_1, c_2 are a speed law's K, L, M (units of y per (m/s)^k).
    """
    x = np.asarray(x, dtype=float) - center
    y = np.asarray(y, dtype=float)
    if x.size < order + 1:
        raise ValueError(f"an order-{order} fit needs at least {order + 1} points, got {x.size}")
    return np.polynomial.polynomial.polyfit(x, y, order)


def eval_polynomial(coef: Sequence[float], x: np.ndarray | float, center: float) -> np.ndarray:
    """Σ c_k (x − center)^k."""
    return np.polynomial.polynomial.polyval(np.asarray(x, dtype=float) - center, np.asarray(coef, dtype=float))


@dataclass(frozen=True)
class LackOfFit:
    """The lack-of-fit F-test of one polynomial order (see module docstring for every symbol)."""

    order: int
    coef: tuple[float, ...]
    ss_lof: float
    ss_pe: float
    dof_lof: int
    dof_pe: int
    F: float
    p: float

    def to_json(self) -> dict[str, object]:
        return {"order": self.order, "coef": list(self.coef), "ss_lof": self.ss_lof, "ss_pe": self.ss_pe,
                "dof_lof": self.dof_lof, "dof_pe": self.dof_pe, "F": _json_float(self.F), "p": _json_float(self.p)}


def _json_float(v: float) -> float | str:
    return v if math.isfinite(v) else str(v)


def f_test_pvalue(ss_lof: float, ss_pe: float, dof_lof: int, dof_pe: int) -> tuple[float, float]:
    """(F, p) of the lack-of-fit test. Zero pure error: F = inf and p = 0 when SS_lof > 0 (no scatter explains a
    misfit); F = NaN and p = 1 when SS_lof is 0 too (a perfect fit is not rejected)."""
    if dof_lof < 1 or dof_pe < 1:
        raise ValueError(f"the test needs dof_lof >= 1 and dof_pe >= 1, got {dof_lof} and {dof_pe}")
    ss_lof = max(float(ss_lof), 0.0)
    if ss_pe <= 0.0:
        return (math.nan, 1.0) if ss_lof == 0.0 else (math.inf, 0.0)
    F = (ss_lof / dof_lof) / (ss_pe / dof_pe)
    return float(F), float(stats.f.sf(F, dof_lof, dof_pe))


def lack_of_fit(groups: Groups, order: int, center: float = 1.5) -> LackOfFit:
    """The lack-of-fit F-test of a polynomial of ``order`` fitted to every point of ``groups``.

    Raises ValueError when there are too few groups (m ≤ order + 1) or no repeats (N = m).
    """
    m, n_tot = groups.n_groups, groups.n_points
    dof_lof, dof_pe = m - (order + 1), n_tot - m
    if dof_lof < 1:
        raise ValueError(f"order {order} needs at least {order + 2} speed groups, got {m}")
    if dof_pe < 1:
        raise ValueError("the pure error needs repeats: at least one group with 2 or more points")
    x, y = groups.all_points()
    coef = fit_polynomial(x, y, order, center)
    xbar, ybar = groups.means()
    n = np.array([g.size for g in groups.y])
    ss_lof = float(np.sum(n * (ybar - eval_polynomial(coef, xbar, center)) ** 2))
    ss_pe = float(sum(np.sum((g - g.mean()) ** 2) for g in groups.y))
    F, p = f_test_pvalue(ss_lof, ss_pe, dof_lof, dof_pe)
    return LackOfFit(order, tuple(float(c) for c in coef), ss_lof, ss_pe, dof_lof, dof_pe, F, p)


def lack_of_fit_orders(groups: Groups, orders: Sequence[int] = ORDERS, center: float = 1.5) -> list[LackOfFit]:
    """:func:`lack_of_fit` for each order the groups admit (orders needing more groups are left out)."""
    return [lack_of_fit(groups, k, center) for k in orders if groups.n_groups >= k + 2]


def select_order(tests: Sequence[LackOfFit], rule: str = HIGHEST_P, threshold: float = 0.1,
                 max_order: int | None = None) -> int | None:
    """The selected order among ``tests`` (orders above ``max_order`` are not candidates).

    ``HIGHEST_P``: the highest p-value, the lower order on ties (NaN p-values never win). ``FIRST_ABOVE``: the lowest
    order with p > ``threshold``, or ``None``.
    """
    check_choice("selection rule", rule, SELECTION_RULES)
    cands = [t for t in sorted(tests, key=lambda t: t.order) if max_order is None or t.order <= max_order]
    if not cands:
        return None
    if rule == FIRST_ABOVE:
        return next((t.order for t in cands if t.p > threshold), None)
    best = max(cands, key=lambda t: (t.p if math.isfinite(t.p) else -1.0, -t.order))
    return best.order

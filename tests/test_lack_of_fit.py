"""The lack-of-fit F-test and polynomial-order selection of the key-parameter study (baselines.lack_of_fit)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from baselines.lack_of_fit import (
    FIRST_ABOVE,
    HIGHEST_P,
    Groups,
    f_test_pvalue,
    lack_of_fit,
    lack_of_fit_orders,
    select_order,
)
from baselines.paper_study_data import load_paper_results, load_paper_table1
from baselines.speed_study import KEY_PARAMS, group_results, param_groups


@pytest.fixture(scope="module")
def paper_groups() -> dict[str, Groups]:
    grouped, short = group_results(load_paper_results())
    assert len(grouped) == 9 and not short
    assert all(len(rs) == 5 for rs in grouped.values())
    return {p: param_groups(grouped, p) for p in KEY_PARAMS}


def test_table1_pvalues_reproduced_from_the_papers_45_optimisations(paper_groups):
    table = load_paper_table1()
    assert set(table) == set(KEY_PARAMS)
    for p in KEY_PARAMS:
        tests = lack_of_fit_orders(paper_groups[p], center=1.5)
        assert [t.order for t in tests] == [0, 1, 2]
        assert [t.dof_pe for t in tests] == [36, 36, 36]
        assert [t.dof_lof for t in tests] == [8, 7, 6]
        for t, published in zip(tests, table[p]["p"], strict=True):
            assert abs(t.p - published) <= 0.001, (p, t.order, t.p, published)


def test_highest_p_rule_gives_the_papers_orders_except_its_hip_reference_choice(paper_groups):
    table = load_paper_table1()
    for p in KEY_PARAMS:
        chosen = select_order(lack_of_fit_orders(paper_groups[p]), HIGHEST_P)
        if p == "phi_h_ref":   # the paper chose order 0 although order 2 has the highest p-value
            assert chosen == 2 and table[p]["selected"] == 0
        else:
            assert chosen == table[p]["selected"], p


def test_f_statistic_and_p_value_match_a_hand_computation():
    # ybar = 2, 2, 6; grand mean 10/3; SS_lof(order 0) = 2 (16/9 + 16/9 + 64/9) = 64/3; SS_pe = 2 + 0 + 2 = 4
    g = Groups.from_lists([[1.4, 1.4], [1.5, 1.5], [1.6, 1.6]], [[1.0, 3.0], [2.0, 2.0], [5.0, 7.0]])
    t = lack_of_fit(g, 0)
    assert t.ss_lof == pytest.approx(64 / 3)
    assert t.ss_pe == pytest.approx(4.0)
    assert (t.dof_lof, t.dof_pe) == (2, 3)
    assert t.F == pytest.approx((64 / 3 / 2) / (4 / 3))
    assert t.p == pytest.approx(stats.f.sf(8.0, 2, 3))
    assert t.coef == pytest.approx((10 / 3,))


def test_exactly_linear_group_means_give_p_one_and_order_one():
    rng = np.random.default_rng(3)
    speeds = np.arange(1.3, 1.701, 0.05)
    xs, ys = [], []
    for v in speeds:
        noise = rng.normal(0.0, 0.2, 5)
        xs.append(np.full(5, v))
        ys.append(2.0 - 3.0 * (v - 1.5) + noise - noise.mean())   # group means exactly on the line
    tests = lack_of_fit_orders(Groups.from_lists(xs, ys), center=1.5)
    assert tests[0].p < 1e-6                                     # a constant is rejected
    assert tests[1].ss_lof == pytest.approx(0.0, abs=1e-20)
    assert tests[1].p == pytest.approx(1.0)
    assert tests[1].coef == pytest.approx((2.0, -3.0))
    assert select_order(tests, HIGHEST_P) == 1                   # ties with order 2 go to the lower order
    assert select_order(tests, FIRST_ABOVE, threshold=0.1) == 1


def test_linear_law_with_noisy_repeats_rejects_a_constant_and_accepts_a_line():
    rng = np.random.default_rng(11)
    xs = [v + rng.normal(0.0, 0.01, 5) for v in np.arange(1.3, 1.701, 0.05)]
    ys = [5.0 + 8.0 * (x - 1.5) + rng.normal(0.0, 0.3, 5) for x in xs]
    tests = lack_of_fit_orders(Groups.from_lists(xs, ys), center=1.5)
    assert tests[0].p < 1e-6
    assert tests[1].p > 0.05
    assert tests[1].coef[1] == pytest.approx(8.0, abs=1.0)
    assert select_order(tests, FIRST_ABOVE, threshold=0.05) == 1


def test_zero_pure_error_rejects_a_misfit_and_accepts_a_perfect_fit():
    assert f_test_pvalue(1.0, 0.0, 2, 3) == (math.inf, 0.0)
    F, p = f_test_pvalue(0.0, 0.0, 2, 3)
    assert math.isnan(F) and p == 1.0
    g = Groups.from_lists([[1.4, 1.4], [1.5, 1.5], [1.6, 1.6]], [[1.0, 1.0], [2.0, 2.0], [4.0, 4.0]])
    assert lack_of_fit(g, 0).p == 0.0


def test_too_few_groups_or_no_repeats_are_refused():
    two = Groups.from_lists([[1.4, 1.4], [1.5, 1.5]], [[1.0, 2.0], [2.0, 3.0]])
    with pytest.raises(ValueError, match="speed groups"):
        lack_of_fit(two, 1)
    assert [t.order for t in lack_of_fit_orders(two)] == [0]
    single = Groups.from_lists([[1.4], [1.5], [1.6]], [[1.0], [2.0], [4.0]])
    with pytest.raises(ValueError, match="repeats"):
        lack_of_fit(single, 0)
    with pytest.raises(ValueError, match="values"):
        Groups.from_lists([[1.4, 1.5]], [[1.0]])
    with pytest.raises(ValueError, match="non-finite"):
        Groups.from_lists([[1.4, math.nan]], [[1.0, 2.0]])
    with pytest.raises(ValueError, match="rule"):
        select_order(lack_of_fit_orders(two), "lowest")

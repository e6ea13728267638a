"""The stress-tracking score (coman_run_env.task.stress) and its ``stress`` objective."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from baselines.optim.objectives import evaluate_task
from baselines.optim.spaces import make_space
from baselines.optim.tasks import EvalSpec, EvalTask
from coman_run_env.params import ControllerParams
from coman_run_env.task.stress import STRESS_SCORING, run_stress_cost, stress_score

W = STRESS_SCORING


def test_a_survived_run_costs_its_rms_plus_the_weighted_irregular_share():
    assert run_stress_cost(0.06, 0.2, 40.0, 40.0, fell=False) == pytest.approx(0.06 + W.w_irregular * 0.2)


def test_a_survived_run_counts_the_whole_horizon_even_if_its_last_sample_is_before_the_end():
    assert run_stress_cost(0.06, 0.0, 39.99, 40.0, fell=False) == pytest.approx(0.06)


def test_a_fall_half_way_costs_half_its_measured_cost_and_half_the_fall_cost():
    assert run_stress_cost(0.08, 0.1, 20.0, 40.0, fell=True) == pytest.approx(0.5 * (0.08 + 0.01) + 0.5 * W.c_fall)


def test_a_run_with_nothing_measured_costs_the_fall_cost_for_the_whole_horizon():
    assert run_stress_cost(float("nan"), float("nan"), 3.0, 40.0, fell=True) == pytest.approx(W.c_fall)


@pytest.mark.parametrize("t_end, duration", [(1.0, 0.0), (1.0, float("nan")), (-1.0, 40.0), (float("inf"), 40.0)])
def test_bad_times_are_refused(t_end, duration):
    with pytest.raises(ValueError):
        run_stress_cost(0.05, 0.1, t_end, duration)


@given(rms=st.floats(0.0, 0.4), irregular=st.floats(0.0, 1.0), t1=st.floats(0.0, 40.0), t2=st.floats(0.0, 40.0))
def test_falling_earlier_never_costs_less_while_running_costs_less_than_falling(rms, irregular, t1, t2):
    early, late = sorted((t1, t2))
    assert run_stress_cost(rms, irregular, early, 40.0) >= run_stress_cost(rms, irregular, late, 40.0) - 1e-12
    assert run_stress_cost(rms, irregular, late, 40.0) >= run_stress_cost(rms, irregular, 40.0, 40.0, False) - 1e-12


def test_the_score_of_several_runs_is_one_minus_their_mean_cost_with_finite_means_of_the_parts():
    runs = [dict(rms=0.05, irregular=0.1, t_end=40.0, duration=40.0, fell=False),
            dict(rms=float("nan"), irregular=float("nan"), t_end=2.0, duration=40.0, fell=True)]
    s = stress_score(runs)
    cost = 0.5 * (0.05 + W.w_irregular * 0.1 + W.c_fall)
    assert s["score"] == pytest.approx(1.0 - cost) and s["cost"] == pytest.approx(cost)
    assert s["rms"] == pytest.approx(0.05) and s["irregular"] == pytest.approx(0.1)
    assert s["survival"] == 0.5 and s["horizon"] == pytest.approx(0.5 * (1.0 + 2.0 / 40.0))
    with pytest.raises(ValueError):
        stress_score([])


def test_stress_objective_scores_the_runs_it_simulates():
    """A real evaluation of the shipped tracking set: one constant-speed run and one stress-command run per seed, 7 s
    each (2 s of metrics from t = 5 s); the fitness is 1 − the mean cost of those runs, whose parts it reports."""
    base = ControllerParams.load("tracking")
    space = make_space("robust", base=base)
    x = tuple(float(v) for v in space.to_unit(base))
    spec = EvalSpec(objective="stress", space="robust", base_params=base.to_dict(), speeds=(1.4,), duration=7.0,
                    random_commands=1)
    out = evaluate_task(EvalTask(0, 0, x, (3,), spec))
    assert out.ok, out.info
    assert out.info["n_runs"] == 2 and out.info["n_fell"] == 0
    assert out.sim_seconds == pytest.approx(14.0)
    assert set(out.components) == {"cost", "rms", "irregular", "survival", "horizon"}
    assert out.components["survival"] == 1.0
    c = out.components
    assert out.fitness == pytest.approx(1.0 - (c["rms"] + W.w_irregular * c["irregular"]), abs=1e-12)
    assert 0.0 < c["rms"] < 0.3 and 0.0 <= c["irregular"] <= 1.0 and math.isfinite(out.fitness)
    again = evaluate_task(EvalTask(0, 0, x, (3,), spec))
    assert again.fitness == out.fitness
    other = evaluate_task(EvalTask(0, 0, x, (4,), spec))
    assert other.fitness != out.fitness
    assert np.isfinite(other.fitness)


@pytest.mark.parametrize("kw", [dict(seeds=()), dict(random_commands=-1), dict(random_commands=True),
                                dict(speeds=(), random_commands=0)])
def test_stress_evaluate_refuses_empty_or_bad_run_lists(kw):
    from coman_run_env.evaluation import stress_evaluate

    with pytest.raises(ValueError):
        stress_evaluate(ControllerParams.paper(), **{"duration": 1.0, **kw})

"""The survival score of robustness searches (coman_run_env.task.robustness) and its ``survival`` objective."""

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
from coman_run_env.task.robustness import mean_speed_from, run_survival_score, survival_score


def test_a_full_run_at_its_speed_scores_1000():
    r = run_survival_score(30.0, 30.0, 1.52, 1.5)
    assert r == {"score": 1000.0, "survival": 1000.0, "speed_factor": 1.0}


def test_a_fall_half_way_scores_500():
    assert run_survival_score(15.0, 30.0, 1.5, 1.5)["score"] == pytest.approx(500.0)


def test_speed_error_beyond_the_flat_top_scales_the_survival_points_down():
    # 0.055 m/s slow: 0.03 beyond the 0.025 tolerance, × 20 per m/s = 0.6 lost
    r = run_survival_score(30.0, 30.0, 1.445, 1.5)
    assert r["speed_factor"] == pytest.approx(0.4)
    assert r["score"] == pytest.approx(400.0)
    # the bar, 0.05 m/s off, keeps half; 0.075 m/s off and beyond keeps nothing
    assert run_survival_score(20.0, 30.0, 1.65, 1.6)["score"] == pytest.approx(1000.0 * 2 / 3 * 0.5)
    assert run_survival_score(30.0, 30.0, 1.80, 1.65)["score"] == 0.0


def test_speed_is_not_scored_for_time_varying_commands():
    assert run_survival_score(30.0, 30.0, 1.0, None)["speed_factor"] == 1.0
    assert run_survival_score(3.0, 30.0, None, None)["score"] == pytest.approx(100.0)


def test_a_constant_command_run_without_a_measured_speed_scores_nothing():
    assert run_survival_score(5.99, 30.0, 1.5, 1.5)["score"] == 0.0
    assert run_survival_score(30.0, 30.0, float("nan"), 1.5)["score"] == 0.0
    assert run_survival_score(6.0, 30.0, 1.5, 1.5)["score"] == pytest.approx(200.0)
    assert run_survival_score(6.0, 30.0, 1.0, 1.5)["score"] == 0.0
    # a horizon too short for the speed window is scored by survival alone
    assert run_survival_score(1.5, 1.5, None, 1.5)["score"] == 1000.0


def test_bad_run_times_are_refused():
    with pytest.raises(ValueError, match="duration"):
        run_survival_score(1.0, 0.0, 1.5, 1.5)
    with pytest.raises(ValueError, match="t_end"):
        run_survival_score(31.0, 30.0, 1.5, 1.5)
    with pytest.raises(ValueError, match="at least one run"):
        survival_score([])


@given(t=st.floats(0.0, 30.0), dv=st.floats(-0.5, 0.5), v_ref=st.floats(1.0, 2.0))
def test_score_is_survival_times_a_speed_factor_in_0_1(t, dv, v_ref):
    r = run_survival_score(t, 30.0, v_ref + dv, v_ref)
    assert 0.0 <= r["speed_factor"] <= 1.0
    assert r["score"] == pytest.approx(r["survival"] * r["speed_factor"])
    assert 0.0 <= r["score"] <= 1000.0
    if abs(dv) <= 0.025 - 1e-9 and t >= 6.0:
        assert r["speed_factor"] == 1.0


@given(t1=st.floats(0.0, 30.0), t2=st.floats(0.0, 30.0), dv=st.floats(-0.3, 0.3))
def test_falling_earlier_never_scores_more_than_surviving_longer_at_the_same_speed(t1, t2, dv):
    """The property the additive first form lacked: an early fall must not escape the speed term."""
    a, b = sorted((t1, t2))
    assert (run_survival_score(a, 30.0, 1.5 + dv, 1.5)["score"]
            <= run_survival_score(b, 30.0, 1.5 + dv, 1.5)["score"] + 1e-9)


def test_several_runs_score_their_mean():
    runs = [run_survival_score(30.0, 30.0, 1.5, 1.5), run_survival_score(6.0, 30.0, None, None)]
    assert survival_score(runs) == {"score": 600.0, "survival": 600.0, "speed_factor": 1.0}


def test_mean_speed_uses_the_samples_from_5_s():
    t = np.arange(0.0, 10.0, 0.01)
    v = np.where(t < 5.0, 0.0, 1.5)
    assert mean_speed_from(t, v) == pytest.approx(1.5)
    assert math.isnan(mean_speed_from(t[:100], v[:100]))


def test_survival_objective_scores_the_runs_it_simulates():
    """A real evaluation: the paper set starts in flight and stays up for 1.5 s at two speeds (no fall), so the
    score is 1000 with no speed term (no samples from 5 s); the paper's fitness of the same runs is kept."""
    base = ControllerParams.paper()
    space = make_space("tracking", base=base)
    x = tuple(space.to_unit(base))
    spec = EvalSpec(objective="survival", space="tracking", base_params=base.to_dict(), speeds=(1.4, 1.5),
                    duration=1.5)
    out = evaluate_task(EvalTask(0, 0, x, (3,), spec))
    assert out.ok, out.info
    assert out.info["n_runs"] == 2 and out.info["n_fell"] == 0
    assert out.fitness == pytest.approx(1000.0)
    assert out.sim_seconds == pytest.approx(3.0)
    assert set(out.components) == {"survival", "speed_factor", "paper_fitness"}
    sim = evaluate_task(EvalTask(0, 0, x, (3,), EvalSpec(**{**spec.__dict__, "objective": "sim"})))
    assert out.components["paper_fitness"] == pytest.approx(sim.fitness, rel=0, abs=1e-9)

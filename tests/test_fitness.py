"""The 7 fitness components (docs/fitness.md#components, docs/fitness.md#paper-and-code-variants) fed with synthetic
sensor / controller arrays through the kernel."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from coman_run_env import layout as L
from coman_run_env.task import fitness as F
from coman_run_env.task import fitness_accumulators as FA
from coman_run_env.task import metabolics as met
from coman_run_env.task.speed_profiles import fig3_like, piecewise_random, ramp

DT = 0.001
FLIGHT_BEFORE_START = 250.0 * math.exp(-450.0 * 0.1**2)     # 2.7772 (docs/fitness.md#flight-phase)


def arrays() -> tuple[np.ndarray, np.ndarray]:
    """Sensors of a robot standing tall (waist 0.55 m above the soles) and an all-zero controller output."""
    s = np.zeros(L.N_SENSORS)
    s[L.S_WAIST_Z] = 0.55
    return s, np.zeros(L.N_COUT)


def drive(
    m: F.EpisodeMetrics,
    x: np.ndarray,
    v_cmd: float | np.ndarray = 1.5,
    hook: Callable[[int, np.ndarray, np.ndarray], None] | None = None,
    first_tick: int = 1,
) -> None:
    """Feed ticks first_tick, first_tick+1, ... with waist x[i] (soles under the waist) and the command v_cmd[i]."""
    s, c = arrays()
    cmd = np.broadcast_to(np.asarray(v_cmd, dtype=float), x.shape)
    for i in range(x.size):
        k = first_tick + i
        s[L.S_T] = k * DT
        s[L.S_WAIST_X] = x[i]
        s[L.S_SOLE_X_R] = s[L.S_SOLE_X_L] = x[i]
        if hook is not None:
            hook(k, s, c)
        m.update(s, c, cmd[i])


def linear_x(v: float, t_end: float, x0: float = 0.0) -> np.ndarray:
    k = np.arange(1, int(round(t_end / DT)) + 1)
    return x0 + v * k * DT


# --- speed ------------------------------------------------------------------------------------------------------
def test_speed_is_zero_before_the_waist_passes_3m():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 1.9))        # x ≤ 2.85 m
    assert m.fitness().components["speed"] == 0.0


def test_speed_flat_top_gives_full_score_within_0_025():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.52, 10.0), v_cmd=1.5)
    assert m.fitness().components["speed"] == 700.0


def test_speed_outside_flat_top_is_gaussian_with_alpha_85():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.53, 10.0), v_cmd=1.5)
    assert m.fitness().components["speed"] == pytest.approx(648.44704, rel=1e-6)   # 700·exp(−85·0.03²)


def test_speed_mean_is_measured_from_the_3m_start_not_from_t0():
    # 1 m/s until x = 3 m (t = 3 s), then exactly v_ref: the slow start must not count.
    k = np.arange(1, 10001)
    t = k * DT
    x = np.where(t <= 3.0, t, 3.0 + 1.5 * (t - 3.0))
    m = F.EpisodeMetrics()
    drive(m, x, v_cmd=1.5)
    assert m.measurements()["mean_speed"] == pytest.approx(1.5, abs=1e-9)
    assert m.fitness().components["speed"] == 700.0


def test_paper_variant_speed_has_no_flat_top():
    m = F.EpisodeMetrics(variant="paper")
    drive(m, linear_x(1.52, 10.0), v_cmd=1.5)
    assert m.fitness().components["speed"] == pytest.approx(676.60005, rel=1e-6)   # 700·exp(−85·0.02²)


# --- CPG prediction error -----------------------------------------------------------------------------------------
def test_cpg_term_counts_once_waist_passes_half_a_metre():
    def hook(k, s, c):
        c[L.C_PRED_ERR_MEAN] = 0.02

    m = F.EpisodeMetrics()
    drive(m, linear_x(1.0, 0.4), hook=hook)     # x ≤ 0.4 m
    assert m.fitness().components["cpg"] == 0.0
    drive(m, linear_x(1.0, 1.0, x0=0.4), hook=hook, first_tick=401)
    assert m.fitness().components["cpg"] == pytest.approx(322.01821, rel=1e-6)      # 500·exp(−1100·0.02²)


# --- posture ------------------------------------------------------------------------------------------------------
def _pitch_hook(before_2m: float, after_2m: float):
    def hook(k, s, c):
        c[L.C_TORSO_PITCH_EST] = after_2m if s[L.S_WAIST_X] > 2.0 else before_2m
    return hook


def test_posture_flat_top_within_0_1_rad():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 5.0), hook=_pitch_hook(1.0, 0.09))
    assert m.fitness().components["posture"] == 350.0


def test_posture_uses_radians_and_only_samples_beyond_2m():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 5.0), hook=_pitch_hook(1.0, 0.15))
    assert m.measurements()["torso_pitch_mean"] == pytest.approx(0.15)
    assert m.fitness().components["posture"] == pytest.approx(223.16985, rel=1e-6)   # 350·exp(−20·0.15²)


def test_posture_is_the_incremental_mean_of_the_samples():
    def hook(k, s, c):
        c[L.C_TORSO_PITCH_EST] = 0.1 if k % 2 else 0.2

    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 5.0, x0=2.5), hook=hook)   # every tick sampled, alternating 0.1 / 0.2
    assert m.measurements()["torso_pitch_mean"] == pytest.approx(0.15, abs=1e-12)


def test_posture_zero_before_any_sample():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.0, 1.5), hook=_pitch_hook(0.0, 0.0))
    assert m.fitness().components["posture"] == 0.0


def test_paper_variant_posture_is_in_degrees_without_flat_top():
    m = F.EpisodeMetrics(variant="paper")
    drive(m, linear_x(1.5, 5.0), hook=_pitch_hook(0.0, 0.01))
    assert m.fitness().components["posture"] == pytest.approx(0.492786, rel=1e-5)  # 350·exp(−20·0.573°²)


# --- time -----------------------------------------------------------------------------------------------------------
def test_time_term_is_linear_in_elapsed_time():
    m = F.EpisodeMetrics(t_final=70.0)
    drive(m, linear_x(1.5, 7.0))
    assert m.fitness().components["time"] == pytest.approx(30.0)


def test_fall_freezes_every_term_at_the_stop_tick():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 5.0))
    before = m.fitness()
    s, c = arrays()
    s[L.S_T] = 5.001
    s[L.S_WAIST_X] = np.nan                          # the stop tick's sensors are not accumulated
    m.update(s, c, 1.5, status=L.ST_FELL_HEIGHT)
    assert m.frozen and m.t_end == pytest.approx(5.001)
    after = m.fitness()
    drive(m, linear_x(1.5, 2.0, x0=8.0), first_tick=5002)     # ignored
    assert m.fitness() == after
    assert after.components["time"] == pytest.approx(300 * 5.001 / 70)
    for key in ("speed", "cpg", "posture", "distance", "flight", "energy"):
        assert after.components[key] == before.components[key]


# --- distance -------------------------------------------------------------------------------------------------------
def test_distance_slope_is_300_over_three_quarters_of_t_final():
    m = F.EpisodeMetrics(t_final=70.0)
    drive(m, linear_x(2.0, 5.0))                     # d = 10 m
    assert m.fitness().components["distance"] == pytest.approx(10.0 * 300 / 52.5)
    m30 = F.EpisodeMetrics(t_final=30.0)
    drive(m30, linear_x(2.0, 5.0))
    assert m30.fitness().components["distance"] == pytest.approx(10.0 * 300 / 22.5)


def test_distance_saturates_at_300():
    m = F.EpisodeMetrics(t_final=70.0)
    drive(m, linear_x(12.0, 5.0))                    # 60 m > 52.5 m
    assert m.fitness().components["distance"] == 300.0


def test_distance_uses_the_rearmost_of_waist_and_soles():
    def hook(k, s, c):
        s[L.S_SOLE_X_L] = s[L.S_WAIST_X] - 0.3

    m = F.EpisodeMetrics()
    drive(m, linear_x(2.0, 5.0), hook=hook)
    assert m.measurements()["distance"] == pytest.approx(9.7)


def test_distance_stops_growing_when_the_robot_collapses():
    def hook(k, s, c):
        s[L.S_WAIST_Z] = 0.55 if k <= 2500 else 0.40       # waist-to-lowest-sole 0.40 m ≤ 0.45 m after 2.5 s
        s[L.S_SOLE_Z_R] = 0.0

    m = F.EpisodeMetrics()
    drive(m, linear_x(2.0, 5.0), hook=hook)
    assert m.measurements()["distance"] == pytest.approx(5.0)


def test_paper_variant_distance_slope_is_6_per_metre():
    m = F.EpisodeMetrics(variant="paper")
    drive(m, linear_x(2.0, 5.0))
    assert m.fitness().components["distance"] == pytest.approx(60.0)


# --- flight ---------------------------------------------------------------------------------------------------------
def _flight_every(n: int):
    def hook(k, s, c):
        c[L.C_FLIGHT] = 1.0 if k % n == 0 else 0.0
    return hook


def test_flight_before_start_scores_its_zero_ratio_value():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.0, 2.5), hook=_flight_every(2))
    assert m.fitness().components["flight"] == pytest.approx(FLIGHT_BEFORE_START)


def test_flight_saturates_above_ten_percent():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 10.0), hook=_flight_every(5))       # 20 %
    assert m.fitness().components["flight"] == 250.0


def test_flight_below_ten_percent_is_one_sided_gaussian():
    m = F.EpisodeMetrics(variant="paper")                      # ratio recomputed every tick
    drive(m, linear_x(1.5, 10.0), hook=_flight_every(20))      # 5 %
    assert m.measurements()["flight_ratio"] == pytest.approx(0.05, abs=2e-4)
    expected = 250 * math.exp(-450 * (0.1 - m.measurements()["flight_ratio"]) ** 2)
    assert m.fitness().components["flight"] == pytest.approx(expected)
    assert expected == pytest.approx(81.163, abs=0.5)         # 250·exp(−450·0.05²)


def test_flight_ratio_is_stale_between_flights_in_code_variant():
    # start at tick 3001 (x > 3 m at 1 m/s); 50 flight ticks, then 950 ticks without flight
    def hook(k, s, c):
        c[L.C_FLIGHT] = 1.0 if 3001 <= k <= 3050 else 0.0

    code, paper = F.EpisodeMetrics(), F.EpisodeMetrics(variant="paper")
    x = linear_x(1.0, 4.0)
    drive(code, x, hook=hook)
    drive(paper, x, hook=hook)
    assert code.measurements()["flight_ratio"] == 1.0             # 50 / 50, frozen at the last flight tick
    assert paper.measurements()["flight_ratio"] == pytest.approx(50 / 1000)
    assert code.fitness().components["flight"] == 250.0


# --- energy -------------------------------------------------------------------------------------------------------
def _energy_hook(muscle: int, f: float = 1000.0, v: float = -0.1):
    def hook(k, s, c):
        c[L.C_LCE:L.C_LCE + L.N_MUSCLES] = met.SAGITTAL_L_OPT
        c[L.C_FM + muscle] = f
        c[L.C_FCE + muscle] = f
        c[L.C_VCE + muscle] = v
    return hook


def test_energy_term_uses_all_50_muscles_per_metre_beyond_3m_and_28_3574_kg():
    # S = A = 0: every sagittal muscle costs its basal rate; VAS_r adds 0.25·1000·0.1 + 1000·0.1 = 125 W;
    # the 26 held muscles add their constant rate. x = 3 + 1.5 (t − 2) → the start is tick 2001 (x = 3.0015 m).
    vas = L.M_LEG_R + L.VAS
    power = 125.0 + 0.0225 * 6.16 + met.HELD_MUSCLES_RATE_W
    k = np.arange(1, 12001)
    x = 3.0 + 1.5 * (k * DT - 2.0)
    m = F.EpisodeMetrics()
    drive(m, x, hook=_energy_hook(vas))
    n_after = 12000 - 2001                          # ticks accumulated after E(t₃) was stored
    eps = power * n_after * DT / (x[-1] - 3.0) / 28.3574
    assert m.measurements()["energy_per_kg_m"] == pytest.approx(eps, rel=1e-9)
    assert m.fitness().components["energy"] == pytest.approx(200 * math.exp(-0.01 * eps**2), rel=1e-9)


def test_energy_term_is_zero_before_start():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.0, 2.9), hook=_energy_hook(0))
    assert m.fitness().components["energy"] == 0.0


def test_paper_variant_energy_counts_only_the_leg_muscles():
    arm = L.M_ARM_R + L.SFL
    x = linear_x(1.5, 8.0)
    code_arm, paper_arm, paper_none = F.EpisodeMetrics(), F.EpisodeMetrics(variant="paper"), F.EpisodeMetrics(
        variant="paper")
    drive(code_arm, x, hook=_energy_hook(arm))
    drive(paper_arm, x, hook=_energy_hook(arm))
    drive(paper_none, x, hook=_energy_hook(arm, f=0.0, v=0.0))
    assert paper_arm.fitness().components["energy"] == paper_none.fitness().components["energy"]
    assert code_arm.fitness().components["energy"] < paper_arm.fitness().components["energy"]


# --- time-varying commands -------------------------------------------------------------------------------------------
def _tracker(profile, t_end: float, offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Waist x of a robot whose speed over each tick equals command + offset (x_k − x_{k−1} = (v_k + offset)·Δt)."""
    t = np.arange(1, int(round(t_end / DT)) + 1) * DT
    v = np.asarray(profile(t))
    return np.cumsum((v + offset) * DT), v


@pytest.mark.parametrize("profile", [fig3_like(), piecewise_random(3), ramp(4.0, 8.0, 1.3, 1.6)], ids=repr)
def test_perfect_tracker_scores_full_speed_term(profile):
    x, v = _tracker(profile, 30.0)
    m = F.EpisodeMetrics(t_final=30.0, constant_command=False)
    drive(m, x, v_cmd=v)
    assert m.time_varying_scoring
    assert m.measurements()["tracking_rms"] < 1e-9
    assert m.fitness().components["speed"] == 700.0


def test_changing_command_switches_a_constant_declared_run_to_tracking_score():
    x, v = _tracker(fig3_like(), 20.0)
    m = F.EpisodeMetrics(constant_command=True)
    drive(m, x, v_cmd=v)
    assert m.command_changed and m.time_varying_scoring
    assert m.fitness().components["speed"] == 700.0


def test_tracking_offset_is_scored_by_its_mean_square():
    x, v = _tracker(fig3_like(), 30.0, offset=0.05)
    m = F.EpisodeMetrics(t_final=30.0, constant_command=False)
    drive(m, x, v_cmd=v)
    assert m.measurements()["tracking_rms"] == pytest.approx(0.05, rel=1e-6)
    assert m.fitness().components["speed"] == pytest.approx(565.99222, rel=1e-5)     # 700·exp(−85·0.05²)


def test_raw_reference_penalises_the_running_mean_lag_after_a_step():
    # perfect tracker of a 1.4 → 1.6 step at t = 10 s; with the raw command the trailing 1 s mean of the speed
    # differs from the command by 0.2·(j/1000 − 1) on the j-th tick after the step (j = 1..1000).
    t = np.arange(1, 20001) * DT
    v = np.where(t < 10.0 - 1e-9, 1.4, 1.6)
    x = np.cumsum(v * DT)
    m = F.EpisodeMetrics(t_final=20.0, constant_command=False, tracking_reference="raw")
    drive(m, x, v_cmd=v)
    scored = 20000 - int(np.argmax(x > 3.0))         # ticks from the 3 m start to the end, inclusive
    sq = sum((0.2 * (j / 1000 - 1)) ** 2 for j in range(1, 1001))
    assert m.measurements()["tracking_rms"] == pytest.approx(math.sqrt(sq / scored), rel=1e-6)
    matched = F.EpisodeMetrics(t_final=20.0, constant_command=False)
    drive(matched, x, v_cmd=v)
    assert matched.fitness().components["speed"] == 700.0
    assert m.fitness().components["speed"] == pytest.approx(700 * math.exp(-85 * sq / scored), rel=1e-6)


def test_constant_command_keeps_the_original_formula():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.53, 10.0), v_cmd=1.5)
    assert not m.command_changed and not m.time_varying_scoring


# --- totals, reward, aggregation, validation ------------------------------------------------------------------------
def test_fitness_at_reset_is_the_flight_term_only():
    m = F.EpisodeMetrics()
    r = m.fitness()
    assert r.total == pytest.approx(FLIGHT_BEFORE_START)
    assert set(r.components) == set(F.COMPONENT_NAMES)


def test_total_is_sum_and_kernel_total_agrees():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 6.0), hook=_flight_every(4))
    r = m.fitness()
    assert r.total == pytest.approx(sum(r.components.values()))
    assert FA.fitness_total(m.mc, m.ms) == pytest.approx(r.total)


def test_dense_reward_increments_telescope_to_the_final_fitness():
    m = F.EpisodeMetrics()
    prev = FA.fitness_total(m.mc, m.ms)
    total_reward = 0.0
    x = linear_x(1.5, 6.0)
    for i in range(0, x.size, 50):                 # 50 ms env steps
        drive(m, x[i:i + 50], hook=_flight_every(4), first_tick=i + 1)
        r, prev = FA.dense_reward_increment(m.mc, m.ms, prev)
        total_reward += r
    assert total_reward == pytest.approx(m.fitness().total - FLIGHT_BEFORE_START)


def test_saturating_terms_reach_their_maxima():
    def hook(k, s, c):
        c[L.C_FLIGHT] = 1.0 if k % 3 == 0 else 0.0

    m = F.EpisodeMetrics(t_final=10.0)
    drive(m, linear_x(1.5, 10.0), hook=hook)
    comps = m.fitness().components
    assert comps["speed"] == 700 and comps["cpg"] == 500 and comps["posture"] == 350 and comps["flight"] == 250
    assert comps["time"] == pytest.approx(300) and comps["distance"] == pytest.approx(min(300, 15 * 300 / 7.5))


def test_aggregate_is_the_mean_over_runs():
    a = F.FitnessResult(total=10.0, components={n: 10.0 / 7 for n in F.COMPONENT_NAMES})
    b = F.FitnessResult(total=20.0, components={n: 20.0 / 7 for n in F.COMPONENT_NAMES})
    mean = F.aggregate([a, b])
    assert mean.total == pytest.approx(15.0)
    assert mean.components["speed"] == pytest.approx(15.0 / 7)
    assert F.aggregate([a, b], how="sum").total == pytest.approx(30.0)
    with pytest.raises(ValueError):
        F.aggregate([])


def test_reset_clears_the_accumulators():
    m = F.EpisodeMetrics()
    drive(m, linear_x(1.5, 5.0))
    m.reset()
    assert m.fitness().total == pytest.approx(FLIGHT_BEFORE_START)
    assert not m.frozen


@pytest.mark.parametrize("kwargs", [
    {"variant": "nope"}, {"t_final": 0.0}, {"t_final": float("nan")}, {"tracking_reference": "centred"},
    {"feature_window": (10.0, 5.0)}, {"feature_window": "abc"},
])
def test_bad_arguments_raise_value_error(kwargs):
    with pytest.raises(ValueError):
        F.EpisodeMetrics(**kwargs)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.5, 2.5), st.floats(-0.5, 0.5), st.floats(0.0, 0.2))
def test_components_stay_within_their_bounds(v, pitch, err):
    def hook(k, s, c):
        c[L.C_TORSO_PITCH_EST] = pitch
        c[L.C_PRED_ERR_MEAN] = err
        c[L.C_FLIGHT] = float(k % 7 == 0)

    m = F.EpisodeMetrics(t_final=5.0)
    drive(m, linear_x(v, 5.0), v_cmd=1.5, hook=hook)
    maxima = {"speed": 700, "cpg": 500, "posture": 350, "time": 300, "distance": 300, "flight": 250, "energy": 200}
    for key, value in m.fitness().components.items():
        assert 0.0 <= value <= maxima[key] + 1e-9


def test_pure_python_path_matches_compiled(tmp_path):
    script = (
        "import numpy as np, json\n"
        "from coman_run_env import layout as L\n"
        "from coman_run_env.task.fitness import EpisodeMetrics\n"
        "m = EpisodeMetrics(t_final=6.0)\n"
        "s = np.zeros(L.N_SENSORS); c = np.zeros(L.N_COUT); s[L.S_WAIST_Z] = 0.55\n"
        "for k in range(1, 6001):\n"
        "    s[L.S_T] = k * 1e-3; s[L.S_WAIST_X] = s[L.S_SOLE_X_R] = s[L.S_SOLE_X_L] = 1.45 * k * 1e-3\n"
        "    c[L.C_FLIGHT] = float(k % 4 == 0); c[L.C_STIM + 3] = 0.5; c[L.C_TORSO_PITCH_EST] = 0.12\n"
        "    m.update(s, c, 1.5)\n"
        "print(json.dumps(m.fitness().components))\n"
    )
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    py = json.loads(out.stdout)
    m = F.EpisodeMetrics(t_final=6.0)

    def hook(k, s, c):
        c[L.C_FLIGHT] = float(k % 4 == 0)
        c[L.C_STIM + 3] = 0.5
        c[L.C_TORSO_PITCH_EST] = 0.12

    drive(m, 1.45 * np.arange(1, 6001) * DT, hook=hook)
    for key, value in m.fitness().components.items():
        assert py[key] == pytest.approx(value, rel=1e-12)


@njit(cache=False)
def _compiled_loop(mc, ms, s, c, n):
    for k in range(1, n + 1):
        s[L.S_T] = k * 1e-3
        s[L.S_WAIST_X] = 1.45 * k * 1e-3
        c[L.C_FLIGHT] = 1.0 if k % 4 == 0 else 0.0
        FA.metrics_update(mc, ms, s, c, 1.5, 0)
    return FA.fitness_total(mc, ms)


def test_kernel_is_callable_from_compiled_code():
    def hook(k, s, c):
        c[L.C_FLIGHT] = 1.0 if k % 4 == 0 else 0.0
        s[L.S_SOLE_X_R] = s[L.S_SOLE_X_L] = 0.0

    compiled = F.EpisodeMetrics(t_final=6.0)
    s, c = arrays()
    total = _compiled_loop(compiled.mc, compiled.ms, s, c, 6000)
    python = F.EpisodeMetrics(t_final=6.0)
    drive(python, 1.45 * np.arange(1, 6001) * DT, hook=hook)
    assert total == pytest.approx(python.fitness().total, rel=1e-12)
    assert np.array_equal(compiled.ms, python.ms)

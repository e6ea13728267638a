"""End-to-end tests of Simulation / simulate() / evaluate() with the paper's parameters."""

from __future__ import annotations

import numpy as np
import pytest

from coman_run_env import ControllerParams, assets_dir, evaluate, simulate
from coman_run_env import layout as L
from coman_run_env.body.contact import CS_GROUND, N_CS
from coman_run_env.body.physics import PS_CONTACT
from coman_run_env.params import CommandLead, TauFeedback
from coman_run_env.simulation import TRACE_KEYS, Simulation
from coman_run_env.task.speed_profiles import constant, steps


def test_same_seed_gives_an_identical_run_and_another_seed_a_different_one():
    a = simulate(None, 1.5, duration=0.6, seed=3)
    b = simulate(None, 1.5, duration=0.6, seed=3)
    c = simulate(None, 1.5, duration=0.6, seed=4)
    assert a.fitness.total == b.fitness.total
    for k in TRACE_KEYS:
        np.testing.assert_array_equal(a.trace[k], b.trace[k])
    assert not np.array_equal(a.trace["v"], c.trace["v"])


def test_torque_noise_off_makes_the_seed_irrelevant():
    a = simulate(None, 1.5, duration=0.4, seed=1, torque_noise=False)
    b = simulate(None, 1.5, duration=0.4, seed=2, torque_noise=False)
    np.testing.assert_array_equal(a.trace["v"], b.trace["v"])


def test_trace_is_sampled_every_10_ms_with_equal_lengths():
    r = simulate(None, 1.5, duration=0.5, seed=0)
    n = len(r.trace["t"])
    assert n == 50
    assert all(len(r.trace[k]) == n for k in TRACE_KEYS)
    np.testing.assert_allclose(np.diff(r.trace["t"]), 0.01, atol=1e-9)
    assert r.trace["strike_r"].sum() >= 1          # the run starts in flight and lands on the right heel at 78 ms


def _stage_free_set() -> ControllerParams:
    """A 62.5 µs set without reference stages: the CMA-ES half of the matched pair with its stages removed."""
    return ControllerParams.load("tracking_cma").with_options(reference=())


def _kernel_reference(p: ControllerParams, commands: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The controller's shaped reference and its speed estimate v̂ (kernel state) [m/s] at each 1 ms tick while it
    is fed ``commands`` (seed 0, torque noise on)."""
    sim = Simulation(p, duration=len(commands) * 1e-3 + 1.0, seed=0)
    ref, v_hat = [], []
    for c in commands:
        sim.advance(float(c), 1)
        ref.append(sim.controller.shaped_reference)
        v_hat.append(sim.controller.speed_estimate)
    assert not sim.done
    return np.array(ref), np.array(v_hat)


def test_a_command_lead_adds_the_commands_slope_over_its_window():
    """A ``command_lead`` stage T = 0.5 s, window h = 0.3 s, on a ramp of 0.2 m/s² from 1.5 m/s starting at 1 s: the
    controller uses c + T·(c(t) − c(t − h))/h, i.e. the command plus 0.1 m/s once the window lies on the ramp, and the
    command itself before the ramp."""
    p = _stage_free_set()
    t = np.arange(2500) * 1e-3
    c = 1.5 + 0.2 * np.clip(t - 1.0, 0.0, None)
    ref, _ = _kernel_reference(p.with_options(reference=[CommandLead(time=0.5, window=0.3)]), c)
    np.testing.assert_allclose(ref[:1001], c[:1001], rtol=0, atol=1e-12)           # constant: passes unchanged
    np.testing.assert_allclose(ref[1300:], c[1300:] + 0.5 * 0.2, rtol=0, atol=1e-9)  # on the ramp: + T·slope
    np.testing.assert_allclose(ref[1100], c[1100] + 0.5 * (c[1100] - c[800]) / 0.3, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(_kernel_reference(p, c)[0], c)                    # no stage: the command itself


def test_a_command_lead_gap_of_zero_lets_the_lead_act_only_while_the_body_trails_the_command():
    """The tracking set's lead (gap 0) on a 1.3 → 1.6 m/s ramp at 0.3 m/s²: at every tick the lead ref − c lies in
    [0, max(c − v̂, 0)] (v̂ of the previous tick, read from the kernel), it binds somewhere, and the lead still acts."""
    lead_stage = ControllerParams.load("tracking").reference[0]
    assert lead_stage == CommandLead(time=0.4, window=0.4, gap=0.0)
    p = _stage_free_set().with_options(reference=[lead_stage])
    t = np.arange(5000) * 1e-3
    c = np.clip(1.3 + 0.3 * (t - 3.0), 1.3, 1.6)
    ref, v_hat = _kernel_reference(p, c)
    lead = ref[1:] - c[1:]
    room = np.maximum(c[1:] - v_hat[:-1], 0.0)
    assert np.all(lead >= -1e-12) and np.all(lead <= room + 1e-12)
    unbounded = 0.4 * (c[1:] - np.concatenate([np.full(400, c[0]), c])[1:len(c)]) / 0.4
    assert np.any(lead < unbounded - 0.01)                                   # the bound binds ...
    assert lead.max() > 0.05                                                 # ... and the lead still acts


def test_a_command_lead_leaves_a_constant_command_run_bit_for_bit_unchanged():
    """Under a constant command the lead term is exactly zero, so every constant-speed result of a set (survival,
    speed error, gait features) holds for the same set with a command lead."""
    p = _stage_free_set()
    a = simulate(p, constant(1.45), duration=3.0, seed=11)
    for gap in (None, 0.0):
        b = simulate(p.with_options(reference=[CommandLead(time=0.4, window=0.4, gap=gap)]), constant(1.45),
                     duration=3.0, seed=11)
        for k in ("x", "v", "v_mean_1s"):
            np.testing.assert_array_equal(a.trace[k], b.trace[k])
        assert a.fitness.total == b.fitness.total


def test_the_command_lead_in_the_controller_equals_shaped_reference_fed_to_it():
    """The kernel's led reference equals ``shaped_reference(command, lead=T, slope_window=h)`` sampled at the ticks,
    fed to a controller without the lead, on a piecewise-random command (to rounding)."""
    from coman_run_env.task.speed_profiles import piecewise_random, shaped_reference

    p = _stage_free_set()
    cmd = piecewise_random(seed=7, duration=8.0)
    t = np.arange(8000) * 1e-3
    led, _ = _kernel_reference(p.with_options(reference=[CommandLead(time=0.4, window=0.4)]), np.asarray(cmd(t)))
    shaped, _ = _kernel_reference(p, np.asarray(shaped_reference(cmd, lead=0.4, slope_window=0.4)(t)))
    assert np.ptp(np.asarray(cmd(t))) > 0.05                                      # the command does change
    np.testing.assert_allclose(led, shaped, rtol=0, atol=1e-9)


def _controller_stances(params, v, duration, seed):
    """Durations [s] of the right leg's controller stances (strike to take-off) in a run at constant v."""
    sim = Simulation(params, seed=seed, duration=duration)
    t_strike, out = None, []
    while not sim.done and sim.t < duration - 1e-9:
        sim.advance(v, 1)
        if sim.cout[L.C_STRIKE_R] > 0.5:
            t_strike = sim.t
        if sim.cout[L.C_TAKEOFF_R] > 0.5 and t_strike is not None:
            out.append(sim.t - t_strike)
    return np.array(out)


def test_a_shorter_minimum_stance_lets_fast_strides_take_off_earlier_and_the_default_is_the_papers():
    p = ControllerParams.load("tracking")
    paper_min = _controller_stances(p, 1.7, 3.0, seed=2)
    assert paper_min.min() >= 0.2 - 1e-9 and np.abs(paper_min - 0.2).min() < 1.5e-3   # the 0.2 s binds
    short = _controller_stances(p.with_options(min_stance=0.17), 1.7, 3.0, seed=2)
    assert short.min() >= 0.17 - 1e-9 and short.min() < 0.2 - 1e-3
    np.testing.assert_array_equal(simulate(p.with_options(min_stance=0.2), 1.5, duration=1.0, seed=3).trace["v"],
                                  simulate(p, 1.5, duration=1.0, seed=3).trace["v"])


def test_advancing_in_chunks_equals_advancing_tick_by_tick():
    s1 = Simulation(seed=5, duration=1.0)
    s2 = Simulation(seed=5, duration=1.0)
    s1.advance(1.5, 200)
    for _ in range(200):
        s2.advance(1.5, 1)
    np.testing.assert_array_equal(s1.sensors, s2.sensors)
    np.testing.assert_array_equal(s1.cout, s2.cout)


def test_speed_law_override_sets_the_eight_parameters_and_none_restores_the_laws():
    sim = Simulation(seed=0, duration=1.0, torque_noise=False)
    values = np.array([0.05, 6.0, 9.0, 6.0, 2.5, 10.0, 4.6, 6.9])
    at_v_c = ControllerParams.paper().speed_laws(1.3, n_strikes=0)      # before the 6th strike: constant terms
    sim.set_speed_law_values(values)                                      # default: held until the 6th strike
    sim.advance(1.3, 5)
    np.testing.assert_allclose(sim.cout[L.C_LAWS:L.C_LAWS + L.N_LAWS], at_v_c)
    sim.set_speed_law_values(values, hold_until_switch=False)
    sim.advance(1.3, 5)
    np.testing.assert_allclose(sim.cout[L.C_LAWS:L.C_LAWS + L.N_LAWS], values)
    sim.set_speed_law_values(None)
    sim.advance(1.3, 1)
    np.testing.assert_allclose(sim.cout[L.C_LAWS:L.C_LAWS + L.N_LAWS], at_v_c)
    with pytest.raises(ValueError, match="8 speed-law values"):
        sim.set_speed_law_values(np.ones(3))


def test_evaluate_averages_the_runs_and_counts_simulated_seconds():
    rep = evaluate(ControllerParams.paper(), speeds=(1.4, 1.5), seeds=(0,), duration=0.5)
    assert len(rep.runs) == 2
    assert rep.sim_seconds == pytest.approx(sum(r.sim_seconds for r in rep.runs))
    assert rep.fitness == pytest.approx(np.mean([r.fitness.total for r in rep.runs]))
    for name, value in rep.components.items():
        assert value == pytest.approx(np.mean([r.fitness.components[name] for r in rep.runs]))


def test_evaluate_adds_seeded_random_command_runs_per_seed():
    kw = dict(speeds=(1.5,), seeds=(0, 1), duration=3.0, random_commands=2, keep_traces=True)
    rep = evaluate(ControllerParams.paper(), **kw)
    assert len(rep.runs) == 2 + 2 * 2
    const, rand = rep.runs[:2], rep.runs[2:]
    assert all(r.meta["v_ref"] == 1.5 for r in const)
    assert all(r.meta["v_ref"] is None and "piecewise_random" in r.meta["command"] for r in rand)
    cmds = [r.trace["v_cmd"] for r in rand]
    assert len({c.tobytes() for c in cmds}) == 4                          # four different commands
    assert all(1.25 <= c.min() and c.max() <= 1.70 for c in cmds)
    assert rep.fitness == pytest.approx(np.mean([r.fitness.total for r in rep.runs]))
    again = evaluate(ControllerParams.paper(), **kw)
    assert [r.fitness.total for r in again.runs] == [r.fitness.total for r in rep.runs]


@pytest.mark.parametrize("kwargs", [{"random_commands": -1}, {"random_commands": 1.5},
                                    {"random_commands": 1, "command_range": (1.7, 1.3)}])
def test_evaluate_rejects_bad_random_command_settings(kwargs):
    with pytest.raises(ValueError):
        evaluate(ControllerParams.paper(), speeds=(1.5,), duration=0.1, **kwargs)


def test_time_varying_profile_is_scored_against_the_command():
    prof = steps([0.0, 0.3], [1.5, 1.3])
    r = simulate(None, prof, duration=0.5, seed=0)
    assert r.trace["v_cmd"][-1] == pytest.approx(1.3)
    assert r.trace["v_ref"][0] == pytest.approx(1.5)


def test_reference_is_fed_to_the_controller_while_the_command_is_scored():
    cmd = steps([0.0, 2.0], [1.5, 1.4])
    ref = steps([0.0, 2.0], [1.5, 1.6])
    r = simulate(None, cmd, duration=3.0, seed=3, reference=ref)
    base = simulate(None, cmd, duration=3.0, seed=3)
    t = r.trace["t"]
    np.testing.assert_array_equal(r.trace["v_cmd"], cmd(t))
    np.testing.assert_array_equal(r.trace["v_ref"], ref(t))
    np.testing.assert_array_equal(base.trace["v_ref"], cmd(t))
    np.testing.assert_array_equal(r.trace["x"][t < 2.0], base.trace["x"][t < 2.0])   # same run until they differ


@pytest.mark.parametrize("kwargs, match", [({"fidelity": "exact"}, "fidelity"), ({"duration": -1.0}, "duration")])
def test_bad_simulation_arguments_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Simulation(**kwargs)


def test_non_finite_target_speed_is_rejected():
    sim = Simulation(duration=1.0)
    with pytest.raises(ValueError, match="finite"):
        sim.advance(float("nan"), 10)


def test_paper_parameters_run_20_s_noise_free_at_1p475():
    """Regression guard for the paper gait: no fall, alternating strikes, speed and flight in the paper's
    bands. Under the paper profile's 62.5 µs step; at the original's nominal 125 µs our integration is
    under-resolved and this run falls after 4.3 s (README, "Fidelity profiles")."""
    r = simulate(ControllerParams.paper(), constant(1.475), duration=20.0, seed=0, torque_noise=False)
    tr = r.trace
    assert not r.fell, f"fell at {r.t_fall:.2f} s"
    # alternating strikes: between two right strikes there is exactly one left strike
    t_r = tr["t"][tr["strike_r"] > 0.5]
    t_l = tr["t"][tr["strike_l"] > 0.5]
    assert len(t_r) > 30 and abs(len(t_r) - len(t_l)) <= 1
    counts = np.histogram(t_l, bins=t_r)[0]
    assert np.all(counts == 1)
    running = tr["t"] > 5.0
    assert abs(np.mean(tr["v"][running]) - 1.455) <= 0.05
    assert 0.20 <= r.features["flight_ratio"] <= 0.40


def test_training_ground_changes_nothing_before_10s_and_raises_bumps_after():
    params = ControllerParams.load(assets_dir() / "params" / "initial_1p5.json")   # runs 70 s at 1.4 m/s
    flat_sim = Simulation(params, duration=11.0, seed=3)
    bumpy_sim = Simulation(params, training_ground=True, duration=11.0, seed=3)
    for sim in (flat_sim, bumpy_sim):
        sim.advance(1.4, 10_000)
        assert not sim.done
    np.testing.assert_array_equal(bumpy_sim.physics.data.qpos, flat_sim.physics.data.qpos)
    cs = bumpy_sim.physics.ps[PS_CONTACT:PS_CONTACT + N_CS]
    assert cs[CS_GROUND] == 0.0
    for sim in (flat_sim, bumpy_sim):
        sim.advance(1.4, 1_000)
    flat, bumpy = flat_sim.result(), bumpy_sim.result()
    if not bumpy.fell:
        assert cs[CS_GROUND] == pytest.approx(0.015, rel=0.01)      # grown to h_max at t_final
    assert cs[CS_GROUND] > 0.0
    assert np.all(np.abs(cs[CS_GROUND + 1:CS_GROUND + 3] - bumpy.trace["x"][-1]) < 1.0)  # recent strikes
    assert np.array_equal(flat.trace["x"][:1000], bumpy.trace["x"][:1000])


def test_a_bump_under_a_foot_changes_the_run():
    """The bumps sit where the other foot struck, which the running feet rarely meet (none at this gait within 1 s);
    a bump moved under the right foot while it stands on the ground (first right-sole contact after 10.2 s) must
    change the trajectory."""
    params = ControllerParams.load(assets_dir() / "params" / "initial_1p5.json")
    runs = []
    for inject in (False, True):
        sim = Simulation(params, training_ground=True, duration=11.0, seed=3)
        sim.advance(1.4, 10_200)
        while sim.sensors[L.S_F_SOLE_R] <= 0.0:
            assert sim.t < 10.8, "no right-foot contact between 10.2 and 10.8 s"
            sim.advance(1.4, 1)
        if inject:
            cs = sim.physics.ps[PS_CONTACT:PS_CONTACT + N_CS]
            cs[CS_GROUND + 2] = sim.sensors[L.S_SOLE_X_R]        # the "left strike" the right foot's bump follows
        sim.advance(1.4, 100)
        runs.append(sim.physics.data.qpos.copy())
    assert not np.array_equal(runs[0], runs[1])


def test_controller_params_pickle_round_trip():
    import pickle

    p = ControllerParams.paper().replace(theta_ref=0.09)
    q = pickle.loads(pickle.dumps(p))
    assert q.to_dict() == p.to_dict()


def test_speed_feedback_on_tau_shortens_tau_when_the_body_runs_slower_than_its_reference():
    """A ``tau_feedback`` stage k: τ = τ(v) + k·(τ(v) − τ(v − e)), e = clip(v − v̂, ±0.2 m/s) from the 6th strike on,
    v̂ the controller's low-passed waist speed; the other seven laws stay at v. τ falls with speed, so a body slower
    than v (e > 0) gets a shorter τ."""
    base = ControllerParams.load("tracking").with_options(reference=())
    p = base.with_options(reference=[TauFeedback(gain=1.5)])
    sim = Simulation(p, seed=0, torque_noise=False, duration=9.0)
    checked = 0
    for tick in range(1, 9001):
        v = 1.35 if tick <= 4000 else 1.55
        sim.advance(v, 1)
        if tick in (3000, 4001, 4300, 9000):
            assert sim.cout[L.C_N_STRIKES] >= 6
            e = min(max(v - sim.controller.speed_estimate, -0.2), 0.2)
            tau_v, tau_e = (float(base.speed_laws(x)[0]) for x in (v, v - e))
            laws = sim.cout[L.C_LAWS: L.C_LAWS + L.N_LAWS]
            assert laws[0] == pytest.approx(tau_v + 1.5 * (tau_v - tau_e), abs=1e-12)
            np.testing.assert_allclose(laws[1:], base.speed_laws(v)[1:], rtol=0, atol=1e-12)
            if tick == 4001:                          # just after the step the body is slower: shorter τ
                assert e > 0.1 and laws[0] < tau_v
            checked += 1
    assert checked == 4 and not sim.done


def test_the_feedback_on_tau_leaves_overridden_speed_laws_as_set():
    """With the env's action_mode="params" the eight values are the action: no τ stage may change τ."""
    p = ControllerParams.load("tracking")
    sim = Simulation(p, seed=0, duration=4.0, torque_noise=False)
    values = np.array(p.speed_laws(1.45))
    sim.set_speed_law_values(values, hold_until_switch=False)
    sim.advance(1.35, 2500)
    sim.advance(1.6, 500)                       # a step: the lead and a speed deficit would both act on τ
    assert sim.cout[L.C_N_STRIKES] >= 6 and not sim.done
    np.testing.assert_array_equal(sim.cout[L.C_LAWS:L.C_LAWS + L.N_LAWS], values)
